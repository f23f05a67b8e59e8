"""The virtual EGS's control logic, one call per 10 ms cycle: sensor values in, actuator
commands out. It knows the gearbox only through its calibration (ratios, elements, how the
valve body is driven), never the plant model, and it is reached only over CAN (``node.py``).

Shifts run through the phases of docs/hydraulics.md §2.3: fast fill and low fill of the
on-coming element, a torque phase (on-coming ramps to the pressure that carries its torque
share, off-going ramps out), an inertia phase (off-going open, on-coming rising, engine torque
reduced) until the turbine is synchronous with the new gear, and an end phase (on-coming to
line pressure). Garage shifts fill the element the calibration's ``[garage]`` names (N->D,
N->R) and ramp slowly. The emergency program switches every solenoid off: maximum line
pressure, lock-up open, the calibration's ``[limp_home]`` gear held by the hydraulics.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from gbtest.egs.calibration import RPM, Calibration

NONE, FAST_FILL, LOW_FILL, TORQUE, INERTIA, END = 0, 1, 2, 3, 4, 5
ADAPT_CYCLES = 2  # what the fill adaptation learns from is seen this many cycles in a row


def smoothstep(x: float) -> float:
    """3x² − 2x³ on 0..1: from 0 to 1 with no slope at either end."""
    return x * x * (3.0 - 2.0 * x)


@dataclass
class Sensors:
    """What the EGS reads from its frames (SI)."""

    engine_speed: float = 0.0  # rad/s
    engine_torque: float = 0.0  # N·m
    driver_torque: float = 0.0  # N·m
    pedal: float = 0.0  # 0..1
    vehicle_speed: float = 0.0  # m/s
    brake: bool = False
    turbine_speed: float = 0.0  # rad/s
    output_speed: float = 0.0  # rad/s
    oil_temp: float = 80.0  # °C
    selector: str = "N"
    manual_gear: int = 0  # the gear asked for in the manual gate (0: automatic)
    valid: bool = False  # a sensor frame has arrived since power-on


@dataclass
class Commands:
    currents: dict[str, float] = field(default_factory=dict)  # EDS name -> A
    mv: list[int] = field(default_factory=list)  # MV states, in the calibration's order
    lockup: int = 0  # 0 open, 1 slip, 2 closed
    gear_actual: str = "N"
    gear_target: str = "N"
    phase: int = NONE
    emergency: bool = False
    fault: int = 0
    torque_limit: float = 1e9  # N·m
    torque_request: bool = False


@dataclass
class Shift:
    start: float
    frm: str
    to: str
    on: str | None  # on-coming element (None: the freewheel takes over)
    off: str | None  # off-going element (None: the freewheel lets go)
    kind: str  # "up", "down", "garage"
    phase: int = FAST_FILL
    t_phase: float = 0.0
    p_on: float = 0.0  # bar
    p_off: float = 0.0
    p_torque: float = 0.0
    p_start: float = 0.0  # the on-coming pressure as the inertia phase began
    p_release: float = 0.0  # the off-going pressure the torque phase ramps out from
    departed: bool = False  # the turbine has left the old gear's speed (the speed change began)
    # a garage shift: the turbine's free-running speed as it began (rad/s; -1: not yet read)
    w_turbine0: float = -1.0
    # for the fill adaptation: how far through the torque phase the speed change began (1:
    # not in it), whether the turbine ran up above the old gear's speed in it, or was pulled
    # below it while the on-coming still filled; consecutive cycles of each
    x_departed: float = 1.0
    flared: bool = False
    bit_early: bool = False
    dep_n: int = 0
    flare_n: int = 0
    bite_n: int = 0
    synced_cycles: int = 0
    # a power-on upshift's inertia phase: the slip it started from (rad/s), its planned
    # duration (s) and the speed controller's integral (rad/s·s)
    slip0: float = 0.0
    plan_s: float = 0.0
    t_plan: float = 0.0  # when the plan began: the phase's start, or the speed change's
    integral: float = 0.0
    x_plan: float = 0.0  # how far through its plan (0..1)
    inertia_nm: float = 0.0  # the torque its planned deceleration takes now (N·m at the input)
    t_end: float = 0.0  # when the end phase began


def _limit_torque(cmd: Commands, limit_nm: float) -> None:
    """Ask the engine for at most this torque (the lowest of the limits asked for)."""
    cmd.torque_limit = min(cmd.torque_limit, limit_nm) if cmd.torque_request else limit_nm
    cmd.torque_request = True


class EgsController:
    """State and logic of the virtual EGS."""

    def __init__(self, cal: Calibration) -> None:
        self.cal = cal
        # its own copy: what one run learns stays in that run (and its summary)
        self.adaptation = copy.deepcopy(cal.adaptation)
        self.gear = "N"
        self.shift: Shift | None = None
        self.emergency = False
        self.fault = 0
        self.last_selector = "N"
        self.lockup_since: float | None = None  # when the lock-up clutch began to close
        self.awake = False  # the first sensor values have been seen
        self.taken_at: float | None = None  # when the gear was recognised at power-on
        # a launch: armed while the car stands with the pedal up, the instant it began
        self.launch_armed = False
        self.launch_at: float | None = None
        # what the fill adaptation changed, shift by shift (summary.json)
        self.adapted: list[dict[str, object]] = []
        self.top = len(cal.forward)  # the highest forward gear's number (read every cycle)
        hw = cal.hw  # an EDS's current over its pressure, read several times a cycle
        self._eds_p_max, self._eds_i_low = hw["eds_p_max_bar"], hw["eds_i_low_a"]
        self._eds_i_span = hw["eds_i_high_a"] - hw["eds_i_low_a"]
        self._channel_offset, self._channel_gain = hw["channel_offset_bar"], hw["channel_gain"]
        # an empty channel's current, normally high or low: what most EDSs get most cycles
        self._empty = {rising: self._eds_current(0.0, rising) for rising in (False, True)}

    # -- pressures to currents --------------------------------------------------------------
    def _eds_current(self, eds_pressure_bar: float, rising: bool) -> float:
        frac = min(max(eds_pressure_bar / self._eds_p_max, 0.0), 1.0)
        if not rising:
            frac = 1.0 - frac
        return self._eds_i_low + frac * self._eds_i_span

    def _channel_current(self, element: str, p_bar: float) -> tuple[str, float]:
        of = self.cal.eds_of[element]
        p_eds = (p_bar - self._channel_offset) / self._channel_gain
        if p_bar <= 0.0:
            p_eds = 0.0
        return of.eds, self._eds_current(p_eds, of.rising)

    def _line_current(self, p_bar: float) -> float:
        hw = self.cal.hw
        p_eds = (p_bar - hw["line_p0_bar"]) / hw["line_gain"]
        return self._eds_current(p_eds, self.cal.eds_of["line"].rising)

    # -- the cycle -----------------------------------------------------------------------------
    def step(self, now: float, s: Sensors, fault: int = 0) -> Commands:
        if fault and not self.emergency:
            self.emergency, self.fault = True, fault
        if self.emergency:
            return self._emergency(s)
        if not self.awake and s.valid:
            self.awake = True
            self._power_on(now, s)
        full = self.cal.hw["line_max_bar"] + 1.0  # more than line: the channel opens fully
        pressures: dict[str, float] = {}
        sel = s.selector
        if sel != self.last_selector:
            self._selector_change(now, sel)
            self.last_selector = sel
        neutral = self.cal.elements["N"]
        if sel in ("P", "N"):
            self.gear, self.shift = "N", None
            pressures = dict.fromkeys(neutral, full)
        elif sel == "R":
            garage = self.cal.garage["R"]
            if self.shift is None and self.gear != garage.gear:
                self.shift = Shift(now, "N", garage.gear, garage.on, None, "garage")
            pressures = dict.fromkeys([*neutral, *self.cal.elements[garage.gear]], full)
        else:
            garage = self.cal.garage["D"]
            if self.shift is None and self.gear == "N":
                self.shift = Shift(now, "N", garage.gear, garage.on, None, "garage")
            if self.shift is None:
                self._decide(now, s)
            applied = set(self.cal.elements.get(self.gear, []))
            if self.shift is not None:  # only what both gears share stays applied
                applied &= set(self.cal.elements.get(self.shift.to, []))
            for e in applied:
                pressures[e] = full
        if self.shift is not None:
            pressures.update(self._run_shift(now, s, full))
        return self._commands(now, s, pressures)

    def _power_on(self, now: float, s: Sensors) -> None:
        """Start-up gear recognition: powered up in D with the car rolling, the EGS takes the
        gear whose ratio the turbine and output speeds show (no garage shift into 1st at
        speed) and holds it for ``startup.hold_s`` before the map may shift; otherwise it
        starts in N as at rest. (Its speed sensors have no direction: R is not recognised.)"""
        st = self.cal.startup
        if s.selector != "D" or s.output_speed < st["min_output_rpm"] * RPM:
            return
        ratio = s.turbine_speed / s.output_speed
        gears = [g for g in self.cal.ratio if g.isdigit()]
        best = min(gears, key=lambda g: abs(ratio - self.cal.ratio[g]))
        if abs(ratio - self.cal.ratio[best]) <= st["ratio_tol_pct"] / 100.0 * self.cal.ratio[best]:
            self.gear, self.last_selector = best, "D"
            self.taken_at = now

    def _selector_change(self, now: float, sel: str) -> None:
        self.shift = None
        if sel in ("P", "N"):
            self.gear = "N"

    def _decide(self, now: float, s: Sensors) -> None:
        g = self.gear
        if not g.isdigit():
            return
        if self.taken_at is not None and now - self.taken_at < self.cal.startup["hold_s"]:
            return  # a gear recognised at power-on is confirmed before the map may shift
        n, top = int(g), self.top
        w_out, pedal = s.output_speed, s.pedal
        if s.manual_gear:
            self._decide_manual(now, s, n)
            return
        if n < top and w_out > self.cal.up[f"{n}-{n + 1}"](pedal):
            # at kickdown too: the full-load line is at the engine's rated speed (a kickdown
            # downshift only goes where the lower gear stays below that line, so no hunting)
            self._start(now, g, str(n + 1), "up")
        elif n > 1 and (
            w_out < self.cal.down[f"{n}-{n - 1}"](pedal)
            or (pedal >= self.cal.kickdown
                and w_out * self.cal.ratio[str(n - 1)] < self.cal.phases["kickdown_max_rpm"] * RPM
                and w_out < self.cal.up[f"{n - 1}-{n}"](1.0))
        ):  # fmt: skip
            self._start(now, g, str(n - 1), "down")

    def _decide_manual(self, now: float, s: Sensors, n: int) -> None:
        """Manual gate: one gear at a time towards the driver's, unless the engine would
        over-rev (no downshift above the kickdown speed limit; an upshift at the full-load
        line) or stall (a downshift below the coast line)."""
        cal, want, w_out = self.cal, s.manual_gear, s.output_speed
        if n < self.top and w_out > cal.up[f"{n}-{n + 1}"](1.0):
            self._start(now, str(n), str(n + 1), "up")  # protects the engine at its limit
        elif n > 1 and w_out < cal.down[f"{n}-{n - 1}"](0.0):
            self._start(now, str(n), str(n - 1), "down")  # protects the engine from stalling
        elif want > n:
            self._start(now, str(n), str(n + 1), "up")
        elif want < n and w_out * cal.ratio[str(n - 1)] < cal.phases["kickdown_max_rpm"] * RPM:
            self._start(now, str(n), str(n - 1), "down")

    def _start(self, now: float, frm: str, to: str, kind: str) -> None:
        el_from, el_to = set(self.cal.elements[frm]), set(self.cal.elements[to])
        on = next(iter(el_to - el_from), None)
        off = next(iter(el_from - el_to), None)
        # A freewheel carries its gear in drive: the element beside it is neither filled in a
        # shift into that gear nor released in one out of it.
        fw = self.cal.freewheel
        if fw is not None and fw.element in (on, off) and fw.gear in (frm, to):
            on = None if on == fw.element else on
            off = None if off == fw.element else off
        self.shift = Shift(now, frm, to, on, off, kind)

    def _run_shift(self, now: float, s: Sensors, full: float) -> dict[str, float]:
        sh, cal, ph = self.shift, self.cal, self.cal.phases
        assert sh is not None
        if sh.kind == "garage":
            # the element bites: it pulls the turbine down from the speed it ran at free
            if sh.w_turbine0 < 0.0:
                sh.w_turbine0 = s.turbine_speed
            bite = sh.w_turbine0 - s.turbine_speed > ph["inertia_start_rpm"] * RPM
            sh.departed = sh.departed or bite
        t = now - sh.start
        p: dict[str, float] = {}
        if sh.phase in (FAST_FILL, LOW_FILL):
            sh.p_off = full  # the off-going element holds the old gear until the torque phase
            if sh.kind == "up" and sh.frm.isdigit() and self.adaptation is not None:
                # the turbine pulled below the old gear's speed while the on-coming still
                # fills: it bit early, against the off-going (overfilled: a tie-up)
                left = self._below_old_gear(s)
                sh.bite_n = sh.bite_n + 1 if left > self.adaptation.flare_rpm * RPM else 0
                sh.bit_early = sh.bit_early or sh.bite_n >= ADAPT_CYCLES
        fill = cal.fill.get(sh.on) if sh.on else None
        # cold oil fills the cylinder more slowly: the fast fill lasts longer
        fast_s = fill.fast_s * cal.fast_factor(sh.on, s.oil_temp) if fill and sh.on else 0.0
        if fill and sh.on and self.adaptation is not None:
            fast_s = max(fast_s + self.adaptation.offset(sh.on, s.oil_temp), 0.0)
        t_fill = (fast_s + fill.low_s) if fill else 0.0
        if sh.phase == FAST_FILL and fill and t < fast_s:
            sh.p_on = fill.fast_bar
        elif sh.phase in (FAST_FILL, LOW_FILL) and fill and t < t_fill:
            sh.phase, sh.p_on = LOW_FILL, fill.low_bar
        elif sh.phase in (FAST_FILL, LOW_FILL):
            sh.phase, sh.t_phase = TORQUE, now
            sh.p_on = fill.low_bar if fill else 0.0
            share = cal.shares.get(f"{min(sh.frm, sh.to)}-{max(sh.frm, sh.to)}", 1.0)
            if sh.kind == "garage":
                share = ph["garage_share"]
            torque = max(s.engine_torque, ph["min_torque_nm"]) * share * ph["torque_margin"]
            sh.p_torque = cal.spring_bar[sh.on] + torque / cal.nm_per_bar[sh.on] if sh.on else 0.0
            sh.p_release = self._release_pressure(s, full)
        if sh.phase == TORQUE:
            dur = ph["garage_ramp_s"] if sh.kind == "garage" else ph["torque_phase_s"]
            x = min((now - sh.t_phase) / dur, 1.0)
            low = fill.low_bar if fill else 0.0
            sh.p_on = low + x * (sh.p_torque - low) if sh.on else 0.0
            if sh.kind == "garage" and not sh.departed:
                # a garage shift's element is ramped towards its (small) torque pressure once
                # it bites, not before: ramped down from the low fill while it still stroked,
                # a cold piston stopped short of its pack (-20 °C: 0.1 mm/s)
                sh.p_on = max(sh.p_on, low)
            if sh.kind == "up" and sh.off is not None:
                # the off-going element holds what the on-coming has not yet taken (with the
                # same margin) and lets go as the on-coming reaches its share
                spring_off = cal.spring_bar[sh.off]
                held = max(1.0 - ph["torque_margin"] * x, 0.0)
                sh.p_off = spring_off * (1.0 - x) + (sh.p_release - spring_off) * held
            else:
                sh.p_off = full * (1.0 - x)
            # A power-on upshift's speed change begins the moment the on-coming element takes
            # over the off-going's torque: the turbine falls below the old gear's speed. The
            # on-coming pressure then stops rising (it sets the output torque of the inertia
            # phase, and every bar more is a step in the car's acceleration) and the engine
            # torque is reduced instead.
            left = self._below_old_gear(s)
            sh.departed = sh.departed or left > ph["inertia_start_rpm"] * RPM
            if self.adaptation is not None:
                # what the adaptation learns from, each seen for ADAPT_CYCLES in a row (one
                # noisy reading is not a flare): the turbine left the old gear's speed, and
                # when; or it ran up above it (the on-coming did not yet hold)
                flare = self.adaptation.flare_rpm * RPM
                sh.dep_n = sh.dep_n + 1 if left > ph["inertia_start_rpm"] * RPM else 0
                if sh.dep_n == ADAPT_CYCLES and sh.x_departed >= 1.0:
                    sh.x_departed = x
                sh.flare_n = sh.flare_n + 1 if -left > flare else 0
                sh.flared = sh.flared or sh.flare_n >= ADAPT_CYCLES
            if x >= 1.0 or (sh.on and sh.kind == "up" and sh.departed):
                sh.phase, sh.t_phase = INERTIA, now
            elif sh.kind == "garage" and self._synced(s):
                sh.phase, sh.t_phase, sh.t_end = END, now, now  # it holds already
        if sh.phase == INERTIA:
            sh.p_off = 0.0
            slip = s.turbine_speed - cal.ratio[sh.to] * s.output_speed
            left = self._below_old_gear(s)
            sh.departed = sh.departed or left > ph["inertia_start_rpm"] * RPM
            # the turbine has left the old gear's speed: down (the change began) or up (a flare)
            moved = abs(left) > ph["inertia_start_rpm"] * RPM
            if sh.on and sh.kind == "up" and (moved or sh.plan_s > 0.0):
                sh.p_on = self._inertia_pressure(now, s, slip)
            elif sh.on:
                # Also an upshift whose torque phase ran out with the turbine still at the old
                # gear's speed (a cold fill still stroking): its plan waits for the speed to
                # move, the pressure on the open-loop ramp. Planned at once, the speed
                # controller wound up against a piston not yet at its pack and the element
                # landed hard (-20 °C 1->2: 39 m/s³). A flare starts the plan: its controller
                # pulls the turbine back.
                sh.p_on = sh.p_torque + ph["inertia_ramp_bar_per_s"] * (now - sh.t_phase)
            # A garage shift's element goes on rising until it holds the turbine (the car
            # stands: the turbine stops) and only then to line pressure: stepped to line
            # pressure while it slipped, it would grab.
            if self._synced(s):
                sh.phase, sh.t_phase, sh.t_end = END, now, now
        if sh.phase == END:
            x = min((now - sh.t_phase) / ph["end_phase_s"], 1.0)
            sh.p_on = sh.p_on + x * (full - sh.p_on) if sh.on else 0.0
            if x >= 1.0:
                self._adapt(now, s)
                self.gear, self.shift = sh.to, None
        if self.shift is not None and t > ph["shift_timeout_s"] + ph["garage_ramp_s"]:
            self.gear, self.shift = sh.to, None  # give up waiting: the gear is taken as reached
        if sh.on:
            p[sh.on] = sh.p_on
        if sh.off:
            p[sh.off] = sh.p_off
        return p

    def _release_pressure(self, s: Sensors, full: float) -> float:
        """Where the off-going element's pressure ramps out from in the torque phase (bar).

        In a power-on upshift it is first dropped to what holds its torque in the old gear,
        with the torque phase's margin: its share is known where it was the on-coming
        element of the shift into the old gear. Held at line pressure instead, it went on
        holding after the on-coming element had taken the torque, the two fought and the
        torque phase's dip deepened (a full-load 2->3: 17 m/s³). Otherwise it ramps out
        from line pressure."""
        sh, cal, ph = self.shift, self.cal, self.cal.phases
        assert sh is not None
        if sh.kind != "up" or sh.off is None or not sh.frm.isdigit():
            return full
        before = str(int(sh.frm) - 1)
        key = f"{before}-{sh.frm}"
        if key not in cal.shares or sh.off not in set(cal.elements[sh.frm]) - set(
            cal.elements.get(before, [])
        ):
            return full
        torque = max(s.engine_torque, ph["min_torque_nm"]) * cal.shares[key] * ph["torque_margin"]
        return min(cal.spring_bar[sh.off] + torque / cal.nm_per_bar[sh.off], full)

    def _adapt(self, now: float, s: Sensors) -> None:
        """After a power-on upshift: a flare in its torque phase lengthens the on-coming
        element's fast fill (for this oil's band), a speed change that began early in it
        shortens the fill, each by the step, within the limit (docs/hydraulics.md §2.5)."""
        sh, a = self.shift, self.adaptation
        assert sh is not None
        if a is None or not a.learn or sh.kind != "up" or sh.on is None:
            return
        if sh.on not in self.cal.fill or sh.on not in a.fast_fill_s:
            return
        early = sh.bit_early or sh.x_departed < a.early_share
        if not (sh.flared or early):
            return
        band = a.band(s.oil_temp)
        old = a.fast_fill_s[sh.on].get(band, 0.0)
        step = a.step_s if sh.flared else -a.step_s
        new = min(max(old + step, -a.max_s), a.max_s)
        a.fast_fill_s[sh.on][band] = new
        self.adapted.append(
            {"t": round(now, 3), "shift": f"{sh.frm}-{sh.to}", "element": sh.on, "band": band,
             "why": "flare" if sh.flared else "early", "fast_fill_s": round(new, 4)}
        )  # fmt: skip

    def stalled(self, now: float) -> bool:
        """A power-on upshift whose speed change has not begun ``watchdog.shift_start_s``
        after its torque phase ended, the on-coming element at its torque pressure (the
        element does not take the torque: it slips, or the turbine speed read is wrong), or
        has not synchronised ``watchdog.shift_sync_s`` after its planned inertia phase (an
        element of the new gear does not hold). An impermissible shift, for the watchdog
        (docs/hydraulics.md §2.6)."""
        sh = self.shift
        if sh is None or sh.kind != "up" or sh.on is None or sh.phase != INERTIA:
            return False
        wd = self.cal.watchdog
        if not sh.departed:
            return now - sh.t_phase > wd["shift_start_s"]
        # begun, but not synchronised long after its plan: the new gear does not hold
        return sh.plan_s > 0.0 and now - sh.t_plan > sh.plan_s + wd["shift_sync_s"]

    def _below_old_gear(self, s: Sensors) -> float:
        """How far the turbine runs below the old gear's speed, rad/s (< 0: above it)."""
        sh = self.shift
        assert sh is not None
        return self.cal.ratio[sh.frm] * s.output_speed - s.turbine_speed

    def _synced(self, s: Sensors) -> bool:
        """The turbine has run at the new gear's speed for two cycles."""
        sh, cal = self.shift, self.cal
        assert sh is not None
        slip = s.turbine_speed - cal.ratio[sh.to] * s.output_speed
        sh.synced_cycles = sh.synced_cycles + 1 if abs(slip) < cal.phases["sync_rpm"] * RPM else 0
        return sh.synced_cycles >= 2

    def _inertia_pressure(self, now: float, s: Sensors, slip: float) -> float:
        """The on-coming pressure of a power-on upshift's inertia phase (bar).

        The slip to the new gear is planned to fall from where the phase began to zero along
        a smoothstep over the planned time (longer the more the pedal asks): it starts and
        ends with no speed gradient. The feedforward is the torque that plan takes: the
        element's share of the engine's torque (as the engine reports it, reduced) plus that
        of the input's inertia times the planned deceleration, so the inertia torque has gone
        before synchronisation and the element locks in on its static torque (a soft
        lock-in). A PI controller on the measured turbine speed adds where it is behind the
        plan. After the planned time the pressure rises on the open-loop ramp: without a
        turbine speed to follow (a frozen sensor) the shift still completes."""
        sh, ph, cal = self.shift, self.cal.phases, self.cal
        assert sh is not None and sh.on is not None
        if sh.plan_s == 0.0:  # the plan's first cycle
            sh.slip0, sh.t_plan = max(slip, 0.0), now
            sh.plan_s = ph["inertia_s_low"] + s.pedal * (ph["inertia_s_full"] - ph["inertia_s_low"])
            sh.integral = 0.0
        elapsed = now - sh.t_plan
        x = min(elapsed / sh.plan_s, 1.0)
        sh.x_plan = x
        planned = sh.slip0 * (1.0 - smoothstep(x))
        decel = sh.slip0 * 6.0 * x * (1.0 - x) / sh.plan_s  # rad/s², the plan's
        sh.inertia_nm = ph["inertia_j_kgm2"] * decel  # N·m the plan's deceleration takes
        error = slip - planned  # rad/s the turbine is above its plan
        sh.integral = min(max(sh.integral + error * cal.cycle_s, -5.0), 5.0)  # anti-windup
        share = cal.shares.get(f"{sh.frm}-{sh.to}", 1.0)
        torque = share * (max(s.engine_torque, 0.0) + ph["inertia_j_kgm2"] * decel)
        torque += ph["inertia_kp_nm"] * error + ph["inertia_ki_nm"] * sh.integral
        late = ph["inertia_ramp_bar_per_s"] * max(elapsed - sh.plan_s, 0.0)
        floor = cal.spring_bar[sh.on] + 0.5 * (sh.p_torque - cal.spring_bar[sh.on])
        return max(cal.spring_bar[sh.on] + torque / cal.nm_per_bar[sh.on] + late, floor)

    def _lockup(self, now: float, s: Sensors) -> tuple[int, float]:
        """Lock-up mode (0 open, 2 closed) and the lock-up EDS's pressure, bar."""
        lu = self.cal.lockup
        wanted = (
            self.shift is None
            and self.gear.isdigit()
            and int(self.gear) >= lu["min_gear"]
            and s.output_speed > lu["min_output_rpm"] * RPM
            and s.pedal < lu["max_pedal_pct"] / 100.0
        )
        if not wanted:
            self.lockup_since = None
            return 0, 0.0
        if self.lockup_since is None:
            self.lockup_since = now
        x = min((now - self.lockup_since) / lu["ramp_s"], 1.0)
        return 2, x * lu["closed_eds_bar"]

    def _commands(self, now: float, s: Sensors, pressures: dict[str, float]) -> Commands:
        cal, sh = self.cal, self.shift
        cmd = Commands()
        currents: dict[str, float] = {}
        best: dict[str, float] = {}
        for element, p_bar in pressures.items():
            eds, amps = self._channel_current(element, p_bar)
            if p_bar >= best.get(eds, -1.0):
                best[eds] = p_bar
                currents[eds] = amps
        # Every EDS that feeds no applied element holds its channel empty.
        for element, of in cal.eds_of.items():
            if element in ("line", "lockup") or of.eds in currents:
                continue
            currents[of.eds] = self._empty[of.rising]
        line = cal.line["idle_bar"] + cal.line["per_nm"] * max(s.engine_torque, 0.0)
        if sh is not None:
            line += cal.line["shift_extra_bar"]
        if self.last_selector == "R":
            line = cal.line["reverse_bar"]
        currents[cal.eds_of["line"].eds] = self._line_current(min(line, cal.hw["line_max_bar"]))
        cmd.lockup, p_lockup = self._lockup(now, s)
        if "lockup" in cal.eds_of:  # a gearbox without a lock-up clutch has no EDS for it
            of = cal.eds_of["lockup"]
            currents[of.eds] = self._eds_current(p_lockup, of.rising)
        cmd.currents = currents
        if sh is not None and sh.kind != "garage":
            key = f"{min(sh.frm, sh.to)}-{max(sh.frm, sh.to)}"
            cmd.mv = list(cal.mv_shift.get(key, cal.mv_gear[sh.to]))
        else:
            target = sh.to if sh is not None else self.gear
            cmd.mv = list(cal.mv_gear.get(target, [0] * len(cal.solenoids)))
        cmd.gear_actual = self.gear
        cmd.gear_target = sh.to if sh is not None else self.gear
        cmd.phase = sh.phase if sh is not None else NONE
        self._launch(now, s, cmd)
        if sh is not None and sh.kind == "garage" and sh.phase != END:
            # The engine is held near idle torque until the element holds: a pedal pressed
            # during the engagement cannot make it grab (then the drive-away lets it go).
            # Until the element bites the engine is held at idle: against a free turbine
            # the garage limit alone let it rev to 1600 rpm while a cold fill still
            # stroked, and the element then landed at that slip (-20 °C: 89 m/s³).
            held = "garage_torque_nm" if sh.departed else "garage_fill_torque_nm"
            _limit_torque(cmd, cal.phases[held])
        elif sh is not None and sh.kind == "up" and sh.phase == INERTIA:
            # The reduction is the torque the planned deceleration takes (J·α, up to
            # torque_reduction of the driver's): the on-coming element then carries its
            # static share throughout, and the car's acceleration stays level. It is none as
            # the speed change begins and none at synchronisation, so nothing steps.
            driver = max(s.driver_torque, 0.0)
            most = cal.phases["torque_reduction"]
            if sh.on is not None:  # none before its plan begins (with the speed change)
                cut = min(sh.inertia_nm / driver, most) if driver > 0.0 and sh.plan_s else 0.0
            else:  # a freewheel's shift has no plan: the reduction over the whole phase
                cut = most
            if cut > 0.0:
                _limit_torque(cmd, (1.0 - cut) * driver)
        return cmd

    def _launch(self, now: float, s: Sensors, cmd: Commands) -> None:
        """A drive-away: when the pedal goes down while the car stands in a driving gear, the
        engine's torque is let go from the garage shift's limit to the driver's along a
        smoothstep (an instant full-throttle launch would jerk the car to the tyres' limit
        in a tenth of a second)."""
        ph, sh = self.cal.phases, self.shift
        garage = ph["garage_torque_nm"]
        standing = s.output_speed < ph["launch_max_rpm"] * RPM
        if s.selector in ("P", "N"):
            self.launch_armed, self.launch_at = False, None
            return
        if sh is not None and sh.kind == "garage" and sh.phase != END:
            self.launch_armed = True  # the garage shift holds the engine until its element holds
            return
        if standing and s.driver_torque <= garage and self.launch_at is None:
            self.launch_armed = True
        elif self.launch_armed and s.driver_torque > garage:
            self.launch_armed, self.launch_at = False, now
        if self.launch_at is None:
            return
        x = (now - self.launch_at) / ph["launch_s"]
        if x >= 1.0:
            self.launch_at = None
            return
        _limit_torque(cmd, garage + smoothstep(x) * max(s.driver_torque - garage, 0.0))

    def _emergency(self, s: Sensors) -> Commands:
        """All solenoids off: the hydraulics hold maximum line pressure and, in D, the limp-home
        gear."""
        cmd = Commands(
            currents={of.eds: 0.0 for of in self.cal.eds_of.values()},
            mv=[0] * len(self.cal.solenoids),
            emergency=True,
            fault=self.fault,
        )
        limp = self.cal.limp_home_gear
        cmd.gear_actual = cmd.gear_target = limp if s.selector == "D" else "N"
        return cmd
