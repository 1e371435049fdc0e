"""Online tracking in closed loop: an encoder, a filter, re-planning and the simulated arm.

:func:`track` runs a conveyor line in simulated time:

- **The belt** follows a :class:`~dpct.model.belt.BeltProfile`; the part rides it from
  ``conveyor.part_start`` along the line.
- **The encoder** reports the part's position along the line at ``encoder_rate``, with
  Gaussian noise of σ = ``noise`` [m], quantised to ``quantum`` [m], from a seeded generator.
- **The filter** is a Kalman filter on the part's position and speed along the line, with a
  constant-speed model driven by white acceleration noise of :data:`BELT_ACCELERATION`
  (measured on paper case 1: 0.03 to 0.06 m/s² tracks a constant belt, a step and a ±10 %,
  1 Hz sinusoid best; 0.1 or more chases the noise, 0.02 or less lags) and the
  encoder's noise and quantisation (σ² = noise² + quantum²/12) as the measurement noise. It
  starts at the scenario's nominal belt, and the loop waits :data:`SETTLE` seconds of
  updates before it trusts it.
- **Re-planning.** The loop starts from ``dpct.plan(scenario)`` (the nominal belt). At each
  update it predicts where the part will be at the plan's catch (its settling time, or now
  once caught) at the filter's speed; when that moves more than ``threshold`` [m] from the
  plan's own prediction, and more than :data:`GATE` standard deviations of the filter's
  prediction there (on paper case 1 the loop then re-plans a third to a quarter as often,
  with errors as small or smaller), it re-plans (:func:`dpct.replan`) from the commanded
  state at t + ``latency`` for the part predicted then. A re-plan that takes longer than one encoder
  period is counted as late. A re-plan that fails leaves the current plan, and the loop
  tries again at the next update: a belt whose speed swings may bring the part back
  within reach. When re-plans have failed for :data:`GIVE_UP` seconds in a row, the plan
  misses the predicted part by more than :data:`MISS` settling tolerances, and the arm
  could no longer stop on the line from the next update's splice, the part counts as lost:
  the loop stops the arm (:func:`dpct.stop`) while it still can, and reports why. It stops
  it at once when the part is past ``hand.end``.
- **The arm** is simulated (:func:`dpct.simulate`, the closed-loop BPC simulator) along the
  spliced reference: the last plan's motion, which keeps every earlier plan's nodes up to
  its splice, so it is the commanded motion from t0.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from numpy.typing import ArrayLike

from dpct._version import __version__
from dpct.atomic import write_text
from dpct.errors import DpctError, InvalidArgument, InvalidInput
from dpct.limit_kinds import KINDS
from dpct.limits import CHECK_RATE
from dpct.model.belt import BeltProfile
from dpct.model.scenario import Scenario
from dpct.numbers import is_count, is_number
from dpct.planning.plan_result import Plan, peak_ratios, sample_path, sample_times
from dpct.planning.planner import plan as plan_scenario
from dpct.planning.replanning import Decision, replan, stop
from dpct.planning.verification import node_forms
from dpct.simulation.result import Simulation
from dpct.simulation.run import simulate

#: The filter's process noise: the belt's acceleration, as a white-noise density [m/s²].
BELT_ACCELERATION = 0.05
#: Updates the filter takes before the loop re-plans on its estimate [s].
SETTLE = 0.15
#: How long re-plans fail in a row [s], while the plan misses the predicted part at its
#: catch by more than :data:`MISS` settling tolerances, before the loop may stop the arm
#: (it does at the last update from which it can still stop on the line).
GIVE_UP = 0.25
MISS = 10.0
#: The predicted catch point must also move more than this many standard deviations of the
#: filter's own prediction there before the loop re-plans: a move within the filter's
#: noise is not one.
GATE = 1.0
#: The weights λ each re-plan tries (:func:`dpct.replan`'s ``tries``): the predecessor's and
#: the next of the ladder, which successive failed re-plans go round.
LOOP_WEIGHTS = 2
#: The first catch also needs the hand's velocity within this many settling velocity
#: tolerances of the part's: a part that only passes the hand is not caught.
CATCH_SPEED = 10.0


@dataclass(frozen=True, eq=False)
class Replan:
    """One re-plan of the loop.

    Attributes:
        time: the encoder update that asked for it [s].
        splice: where the new plan starts, ``time`` + the latency [s].
        latency: its wall time [s].
        moved: how far the predicted catch point had moved [m].
        outcome: ``"ok"``, ``"stop"`` (the belt stopped) or the error's one-line message.
    """

    time: float
    splice: float
    latency: float
    moved: float
    outcome: str


@dataclass(frozen=True, eq=False)
class TrackingRun:
    """The outcome of :func:`track`.

    Attributes:
        scenario: the scenario.
        profile: the belt's profile.
        settings: the loop's settings: encoder rate [Hz], noise [m], quantum [m], latency
            [s], threshold [m] and seed.
        plan: the last plan; its motion is the whole spliced reference from t0.
        replans: every re-plan the loop asked for, in order.
        t: the reference's sample times [s], at max(rate, 1 kHz).
        part: the true part at t, (K, 3) [m].
        hand: the commanded hand at t, (K, 3) [m].
        measured: the encoder's times [s] and positions along the line [m], (M, 2).
        simulation: the closed-loop simulation along the reference.
        first_catch: the first instant the commanded hand comes within the settling
            position tolerance of the true part, moving within :data:`CATCH_SPEED` settling
            velocity tolerances of it [s], or None. (Not within the velocity tolerance
            itself: a belt whose speed changes leaves it in a few milliseconds.)
        errors: the tracking error after the first catch, ``{"reference": (max, rms),
            "simulation": (max, rms)}`` [m].
        peaks: each limit's peak ratio on the reference and in the simulation.
        stopped: why the loop stopped the arm, or None.
        wall_time: the whole loop's wall time, planning and simulation included [s].
    """

    scenario: Scenario
    profile: BeltProfile
    settings: dict
    plan: Plan
    replans: tuple[Replan, ...]
    t: np.ndarray
    part: np.ndarray
    hand: np.ndarray
    measured: np.ndarray
    simulation: Simulation
    first_catch: float | None
    errors: dict
    peaks: dict
    stopped: str | None
    wall_time: float

    def replay_view(self) -> SimpleNamespace:
        """What :func:`dpct.replay` shows: the simulated arm, the part on the true belt."""
        sim = self.simulation
        return SimpleNamespace(
            plan=self.plan,
            t=sim.t,
            q=sim.q,
            hand=sim.hand,
            settling_time=self.first_catch,
            part_positions=self.part_positions,
        )

    @property
    def latencies(self) -> np.ndarray:
        """The wall times of the re-plans that ran, (R,) [s]."""
        return np.array([r.latency for r in self.replans if r.outcome in ("ok", "stop")])

    @property
    def late(self) -> int:
        """Re-plans that took longer than one encoder period."""
        return int(np.sum(self.latencies > 1.0 / self.settings["encoder_rate"]))

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the whole loop."""
        return float(self.t[-1]) / self.wall_time

    def part_positions(self, times: ArrayLike) -> np.ndarray:
        """The true part at times t [s], (K, 3) [m] (for the replay)."""
        return _true_part(self.scenario, self.profile, np.asarray(times, dtype=float))

    def to_dict(self) -> dict:
        """The report: the JSON key ``tracking`` (its schema: docs/design.md §12.3)."""
        latencies = self.latencies
        ok = [r for r in self.replans if r.outcome == "ok"]
        return {
            "dpct_version": __version__,
            "tracking": {
                "settings": self.settings,
                "profile": self.profile.to_list(),
                "first_catch": self.first_catch,
                "error_after_catch": {
                    kind: {"max": e[0], "rms": e[1]} if e is not None else None
                    for kind, e in self.errors.items()
                },
                "peak_ratios": self.peaks,
                "replans": {
                    "count": len(ok),
                    "asked": len(self.replans),
                    "failed": sum(r.outcome not in ("ok", "stop") for r in self.replans),
                    "late": self.late,
                    "latency_median": float(np.median(latencies)) if len(latencies) else None,
                    "latency_max": float(np.max(latencies)) if len(latencies) else None,
                    "events": [_event(r) for r in self.replans],
                },
                "stopped": self.stopped,
                "real_time_factor": self.real_time_factor,
                "wall_time": self.wall_time,
                "tf": float(self.t[-1]),
            },
        }

    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """:meth:`to_dict` as JSON; written to ``path`` when given."""
        text = json.dumps(self.to_dict(), allow_nan=False)
        if path is not None:
            write_text(path, text)
        return text

    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """The motion along the line, one row per reference sample.

        Columns: t [s], the true part's and the commanded hand's positions along the line,
        their difference and the simulated hand's position [m], interpolated between the
        simulation's steps and empty past its last one (the last step at or before tf).
        """
        line = self.scenario.line
        along = (self.part - line.start) @ line.direction
        hand = (self.hand - line.start) @ line.direction
        simulated = np.interp(
            self.t,
            self.simulation.t,
            (self.simulation.hand - line.start) @ line.direction,
            right=np.nan,
        )
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["t", "part", "hand", "error", "simulated_hand"])
        for row in zip(self.t, along, hand, hand - along, simulated, strict=True):
            writer.writerow(["" if np.isnan(v) else f"{v:.9g}" for v in row])
        text = out.getvalue()
        if path is not None:
            write_text(path, text)
        return text

    def summary(self) -> str:
        """A few lines for the terminal."""
        d = self.to_dict()["tracking"]
        replans = d["replans"]
        lines = [
            f"belt            {self.profile.describe()}",
            f"encoder         {self.settings['encoder_rate']:g} Hz, noise "
            f"{self.settings['noise'] * 1e3:g} mm, latency {self.settings['latency'] * 1e3:g} ms",
            f"re-plans        {replans['count']} of {replans['asked']} asked"
            + (f", {replans['failed']} failed" if replans["failed"] else "")
            + (
                f"; latency median {replans['latency_median'] * 1e3:.1f} ms, max "
                f"{replans['latency_max'] * 1e3:.1f} ms, {replans['late']} late"
                if replans["latency_median"] is not None
                else ""
            ),
            "first catch     "
            + (f"{self.first_catch:.3f} s" if self.first_catch is not None else "never"),
        ]
        for kind, e in self.errors.items():
            if e is not None:
                lines.append(
                    f"error after     {kind}: max {e[0] * 1e3:.2f} mm, RMS {e[1] * 1e3:.2f} mm"
                )
        worst = {
            where: max(peaks.items(), key=lambda kv: kv[1])
            for where, peaks in self.peaks.items()
            if peaks
        }
        for where, (kind, ratio) in worst.items():
            lines.append(f"peak ratio      {where}: {ratio:.3f} of the {kind} limit")
        lines.append(f"real time       {self.real_time_factor:.2f}x (loop and simulation)")
        if self.stopped:
            lines.append(f"stopped         {self.stopped}")
        return "\n".join(lines)


def track(
    scenario: Scenario,
    *,
    profile: BeltProfile | Sequence[Sequence[float]] | None = None,
    encoder_rate: float = 100.0,
    noise: float = 1e-4,
    quantum: float = 5e-5,
    latency: float = 0.005,
    threshold: float = 5e-4,
    seed: int = 0,
    progress: bool | None = None,
) -> TrackingRun:
    """Track a part on a belt whose speed changes: encoder, filter, re-plans, simulated arm.

    Args:
        scenario: the tracking scenario; its belt velocity is the nominal one the first
            plan assumes.
        profile: (t [s], speed [m/s]) pairs; default ``scenario.belt_profile``, else the
            constant belt.
        encoder_rate: encoder updates per second [Hz], at most the controller's rate
            (``output.rate``): an update between two of the samples it receives changes
            nothing it does, and a faster encoder only multiplies the re-plans.
        noise: the encoder's Gaussian noise σ [m].
        quantum: its resolution [m]; 0 for none.
        latency: from an update to the splice of its re-plan [s].
        threshold: how far the predicted catch point must move to re-plan [m].
        seed: the noise generator's seed.
        progress: show the loop's progress in simulated time on stderr; default: when
            stderr is a terminal.

    Raises:
        InvalidInput: a bad setting or profile, a scenario without a part, an encoder
            faster than the controller, or an encoder period and latency longer than the
            first plan.
        DpctError: the first plan fails (as :func:`dpct.plan`).
    """
    started = time.perf_counter()
    settings = _settings(scenario, encoder_rate, noise, quantum, latency, threshold, seed)
    belt = _belt(scenario, profile)
    rng = np.random.default_rng(seed)
    line, direction = scenario.line, scenario.line.direction
    current = plan_scenario(scenario)
    period = 1.0 / encoder_rate
    if period > current.tf - latency:
        raise InvalidArgument(
            "track",
            ("encoder_rate", "latency"),
            f"the first encoder update ({period:.4g} s) and its latency ({latency:.4g} s) come "
            f"after the plan's end ({current.tf:.4g} s): the loop would never re-plan",
            "raise the encoder rate or lower the latency",
        )
    measured_t, measured_s, events = [], [], []
    start = float((scenario.part_start - line.start) @ direction)
    estimate = _Kalman(start, scenario.belt_speed, max(noise**2 + quantum**2 / 12.0, 1e-18))
    failing, stopped = None, None  # since when re-plans fail
    retries = 0  # how many in a row
    last_stop: tuple[Plan | None, float] = (None, np.inf)  # a plan, and its latest stop [s]
    k = 1
    bar = _progress(current.tf, sys.stderr.isatty() if progress is None else progress)
    with bar if bar is not None else contextlib.nullcontext():
        while k * period <= current.tf - latency and stopped is None:
            now = k * period
            k += 1
            if bar is not None:
                bar.total = round(current.tf, 3)
                bar.update(round(now - bar.n, 3))
            true = float((_true_part(scenario, belt, now) - line.start) @ direction)
            reading = _reading(true, noise, quantum, rng)
            measured_t.append(now)
            measured_s.append(reading)
            position, speed = estimate.update(now, reading)
            if now < SETTLE:
                continue  # the filter is still settling
            catch = max(current.settling_time or current.tf, now)
            planned = float((current.scenario.part_position(catch) - line.start) @ direction)
            moved = abs(position + speed * (catch - now) - planned)
            if moved <= max(threshold, GATE * estimate.spread(catch - now)):
                continue
            splice = now + latency
            seen = line.start + (position + speed * latency) * direction
            clock = time.perf_counter()
            try:
                nxt = replan(
                    current,
                    splice,
                    part_position=seen,
                    belt_velocity=max(speed, 0.0) * direction,
                    tries=LOOP_WEIGHTS,
                    retry=retries,
                )
            except DpctError as e:
                events.append(Replan(now, splice, time.perf_counter() - clock, moved, str(e)))
                failing = now if failing is None else failing
                retries += 1
                missed = moved > MISS * scenario.settle_position_tol
                gone = position + speed * latency >= line.length  # the part is past hand.end
                waited = now - failing >= GIVE_UP and missed
                if waited and not gone and last_stop[0] is not current:
                    last_stop = (current, _latest_stop(current, splice, period))
                if (missed and gone) or (waited and splice + period > last_stop[1]):
                    stopped = (
                        f"re-plans failed for {now - failing:.3g} s with the part "
                        f"{moved * 1e3:.1f} mm off the plan"
                        + (
                            ", past hand.end"
                            if gone
                            else ", and the arm had to stop while it still could"
                        )
                        + f"; the last: {e}"
                    )
                    try:
                        current = stop(current, splice)
                    except DpctError as halt:
                        stopped += f"; and the arm could not stop on the line: {halt}"
                continue
            spent = time.perf_counter() - clock
            failing, retries = None, 0
            decided = nxt.attempts[0]  # the REPLAN step: what it did, and its first note why
            halted = decided.method == Decision.STOP.value
            events.append(Replan(now, splice, spent, moved, "stop" if halted else "ok"))
            current = nxt
            if halted:
                stopped = decided.notes[0]
    return _report(
        scenario, belt, settings, current, tuple(events), measured_t, measured_s, stopped, started
    )


def _progress(total: float, enabled: bool):
    """A progress bar of the loop in simulated seconds, or None."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=round(total, 3),
        desc="track",
        file=sys.stderr,
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f} of {total:.3f} s simulated "
        "[{elapsed}]",
    )


def _latest_stop(plan: Plan, t: float, period: float) -> float:
    """The latest time in [t, plan.tf] from which the arm can stop on the line [s].

    Bisected to ``period``, taking stopping to get no easier as the plan goes on; -inf
    when it cannot stop from t already.
    """

    def can(at: float) -> bool:
        try:
            stop(plan, at)
        except DpctError:
            return False
        return True

    if not can(t):
        return -np.inf
    low, high = t, plan.tf
    if can(high):
        return high
    while high - low > period:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if can(middle) else (low, middle)
    return low


def _event(replan: Replan) -> dict:
    return {
        "time": replan.time,
        "splice": replan.splice,
        "latency": replan.latency,
        "moved": replan.moved,
        "outcome": replan.outcome,
    }


def _belt(scenario: Scenario, profile) -> BeltProfile:
    """The belt's speed profile: ``profile``, else the scenario's, else its constant belt."""
    if profile is None:
        profile = scenario.belt_profile
    if profile is None:
        return BeltProfile.constant(scenario.belt_speed)
    return profile if isinstance(profile, BeltProfile) else BeltProfile.parse(profile)


def _reading(true: float, noise: float, quantum: float, rng: np.random.Generator) -> float:
    """The encoder's reading of the part at ``true`` [m]: with noise σ, to its resolution."""
    reading = true + noise * rng.standard_normal()
    return quantum * np.round(reading / quantum) if quantum > 0.0 else reading


def _settings(scenario: Scenario, encoder_rate, noise, quantum, latency, threshold, seed) -> dict:
    """The loop's settings, checked, as floats (the seed an int).

    Raises:
        InvalidInput: a scenario without a part, or a bad setting.
    """
    if not scenario.tracks_part:
        raise InvalidInput(
            "a time-optimal traverse has no part to track",
            "track",
            "use a tracking or catch objective",
        )
    if not scenario.is_straight:
        raise InvalidInput(
            "the tracking loop's encoder reads the part along a straight belt under the "
            "hand's line; this scenario has a [[hand.path]] or an arc conveyor",
            "track",
            "track a straight belt, or re-plan with dpct.replan at each observation",
        )
    checks = {
        "encoder_rate": (encoder_rate, lambda v: v > 0, "the encoder rate", "a rate > 0 [Hz]"),
        "noise": (noise, lambda v: v >= 0, "the encoder noise", "a noise σ >= 0 [m]"),
        "quantum": (quantum, lambda v: v >= 0, "the encoder resolution", "a resolution >= 0 [m]"),
        "latency": (latency, lambda v: v >= 0, "the latency", "a latency >= 0 [s]"),
        "threshold": (threshold, lambda v: v >= 0, "the re-plan threshold", "a threshold >= 0 [m]"),
    }
    settings: dict[str, float | int] = {}
    for name, (value, ok, label, what) in checks.items():
        number = value if is_number(value) else None
        if number is None or not np.isfinite(number) or not ok(number):
            raise InvalidArgument("track", (name,), f"{label} is {value!r}", f"give {what}")
        settings[name] = float(number)
    if not (is_count(seed) and seed >= 0):
        raise InvalidArgument("track", ("seed",), f"the seed is {seed!r}", "give an integer >= 0")
    settings["seed"] = int(seed)
    if encoder_rate > scenario.rate:
        raise InvalidArgument(
            "track",
            ("encoder_rate",),
            f"the encoder rate {encoder_rate:g} Hz is above the controller's "
            f"{scenario.rate:g} Hz (output.rate): updates between its samples change nothing",
            f"give at most {scenario.rate:g} Hz, or raise output.rate",
        )
    return settings


def _true_part(scenario: Scenario, belt: BeltProfile, t) -> np.ndarray:
    """The part on the belt at times t [s] (3,) or (K, 3) [m]."""
    along = belt.distance(t)
    return scenario.part_start + np.multiply.outer(along, scenario.line.direction)


class _Kalman:
    """Position [m] and speed [m/s] of the part along the line, by a Kalman filter.

    Constant speed, with white acceleration noise :data:`BELT_ACCELERATION` as the process
    noise.
    """

    def __init__(self, position: float, speed: float, variance: float):
        self.x = np.array([position, speed])
        self.p = np.diag([variance, (0.1 * speed) ** 2 + 1e-12])  # the nominal speed ±10 %
        self.r, self.time = variance, 0.0

    def spread(self, ahead: float) -> float:
        """The standard deviation of the position predicted ``ahead`` seconds on [m]."""
        h = np.array([1.0, ahead])
        return float(np.sqrt(h @ self.p @ h))

    def update(self, now: float, reading: float) -> tuple[float, float]:
        dt = now - self.time
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = BELT_ACCELERATION**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        self.x, self.p = f @ self.x, f @ self.p @ f.T + q
        gain = self.p[:, 0] / (self.p[0, 0] + self.r)
        self.x = self.x + gain * (reading - self.x[0])
        self.p = self.p - np.outer(gain, self.p[0])
        self.time = now
        return float(self.x[0]), float(self.x[1])


def _report(scenario, belt, settings, last, events, measured_t, measured_s, stopped, started):
    t = sample_times(last.tf, max(scenario.rate, CHECK_RATE))
    reference = sample_path(last.scenario, last.path, t, *last.motion.state(t))
    part = _true_part(scenario, belt, t)
    simulation = simulate(last)
    error = reference.hand - part
    on = np.linalg.norm(error, axis=1) <= scenario.settle_position_tol
    relative = np.linalg.norm(np.gradient(error, t, axis=0), axis=1)
    on &= relative <= CATCH_SPEED * scenario.settle_velocity_tol
    first = float(t[np.argmax(on)]) if on.any() else None
    errors: dict[str, tuple[float, float] | None] = {"reference": None, "simulation": None}
    if first is not None and last.scenario.tracks_part:
        after = t >= first
        e = np.linalg.norm(reference.hand - part, axis=1)[after]
        errors["reference"] = (float(e.max()), float(np.sqrt(np.mean(e**2))))
        sim_after = simulation.t >= first
        sim_part = _true_part(scenario, belt, simulation.t[sim_after])
        e = np.linalg.norm(simulation.hand[sim_after] - sim_part, axis=1)
        errors["simulation"] = (float(e.max()), float(np.sqrt(np.mean(e**2))))
    limits = scenario.robot.limits
    on_reference = {
        kind.name: np.vstack([form.of(reference) for form in kind.forms]) for kind in KINDS
    }
    sim_dt = np.diff(simulation.t)[:, None]
    in_simulation = {
        "torque": simulation.tau,
        "velocity": simulation.qd,
        "position": simulation.q,
        "acceleration": np.diff(simulation.qd, axis=0) / sim_dt,
    }
    if last.scenario.check == "nodes":  # the paper's discrete forms, over every node
        on_reference["acceleration"], on_reference["jerk"] = node_forms(
            last.node_r, last.node_rd, last.node_times, last.path
        )
    peaks = {
        where: {
            kind: float(peak_ratios(values, *limits.bounds(kind)).max())
            for kind, values in found.items()
            if limits.has(kind) and len(values)
        }
        for where, found in (("reference", on_reference), ("simulation", in_simulation))
    }
    return TrackingRun(
        scenario=scenario,
        profile=belt,
        settings=settings,
        plan=last,
        replans=events,
        t=t,
        part=part,
        hand=reference.hand,
        measured=np.column_stack([measured_t, measured_s]),
        simulation=simulation,
        first_catch=first,
        errors=errors,
        peaks=peaks,
        stopped=stopped,
        wall_time=time.perf_counter() - started,
    )
