"""Scenarios that are not in the book: the default QuavWind task and the generic wind tasks.

All fly the ``realistic`` preset (priority-mixed, rate-limited rotors; k_t = 0.25 N s/m on the air-relative
velocity) at ctrl_dt = 10 ms / sim_dt = 1 ms, and terminate on ground contact and position error as well as
on divergence.
"""

from __future__ import annotations

from quav_gym import reference as ref
from quav_gym.params import BOOK_QUAV
from quav_gym.randomize import RandomizationSpec
from quav_gym.scenarios.base import InitialState, Scenario, WindSpec, scenario

#: Wind of the default task (docs/tasks.md#default-task-wind-statistics): mean U[3, 6] m/s toward U[0, 2 pi) and
#: MIL-F-8785C turbulence for that wind at h = 5 m ("mil": W20 = the episode's mean wind, no shear), so
#: sigma_u = sigma_v = 0.194 W and sigma_w = 0.1 W. A fixed "moderate" (W20 = 15.43 m/s) would be about 3x
#: the intensity the drawn mean wind implies (gusts of 9-14 m/s on a 4-5 m/s mean); the named severities
#: stay for the stress tasks (``strong-wind``, ``ch3-wind-hover``) and the ``turbulence`` argument.
DEFAULT_WIND = WindSpec(mean=(3.0, 6.0), direction=None, turbulence="mil", altitude=5.0)


def _task(name: str, description: str, reference: ref.Trajectory, wind: WindSpec | None = DEFAULT_WIND,
          randomize: bool = True, duration: float = 20.0) -> Scenario:
    return Scenario(name=name, description=description, reference=reference, duration=duration,
                    preset="realistic", nominal=BOOK_QUAV, wind=wind,
                    randomization=RandomizationSpec() if randomize else None,
                    init=InitialState(pos=None), ctrl_dt=0.01, sim_dt=0.001, strict_termination=True)


@scenario("default")
def default() -> Scenario:
    """The QuavWind task: a 1 m-radius helix at 1 m/s in 3-6 m/s wind with its MIL-F-8785C turbulence, plant +-30 %."""
    return _task("default", "helix r=1 m at 1 m/s climbing 0.1 m/s, wind U[3,6] m/s + MIL-F-8785C Dryden of that "
                 "wind, mass/inertia/drag randomized +-30 %, 20 s", ref.helix((0.0, 0.0, 5.0), 1.0, 1.0, 0.1))


@scenario("ch3-wind-hover")
def ch3_wind_hover() -> Scenario:
    """docs/tasks.md#ch3-wind-hover: hover at (0, 0, 5) m in 5 m/s wind toward +x, moderate Dryden, 40 s."""
    return Scenario(name="ch3-wind-hover", description="hover at 5 m in 5 m/s wind toward +x + moderate Dryden, "
                    "realistic preset, 40 s (not in the book)", reference=ref.hover((0.0, 0.0, 5.0)),
                    duration=40.0, preset="realistic", wind=WindSpec(mean=5.0, direction=0.0, turbulence="moderate"),
                    init=InitialState(pos=(0.0, 0.0, 5.0)), ctrl_dt=0.001, sim_dt=0.001, strict_termination=True,
                    chapter=3, controllers=("st-pid-ismc", "mstftsmc", "st-smc", "ismc"))


@scenario("hover")
def hover() -> Scenario:
    """Hold (0, 0, 5) m in the default wind, plant randomized."""
    return _task("hover", "hover at (0,0,5) m in the default wind, plant randomized, 20 s", ref.hover())


@scenario("step")
def step() -> Scenario:
    """A 1 m diagonal step at t = 2 s in the default wind."""
    return _task("step", "1 m step in x, y and z at t=2 s in the default wind, 20 s",
                 ref.step((0.0, 0.0, 5.0), (1.0, 1.0, 6.0), 2.0))


@scenario("circle")
def circle() -> Scenario:
    """A 1.5 m-radius horizontal circle at 0.75 m/s in the default wind."""
    return _task("circle", "circle r=1.5 m at 0.75 m/s, default wind, 20 s", ref.circle((0.0, 0.0, 5.0), 1.5, 0.5))


@scenario("helix")
def helix() -> Scenario:
    """The default task's helix in calm air and without randomisation (a sanity baseline)."""
    return _task("helix", "the default helix in calm air, nominal plant, 20 s",
                 ref.helix((0.0, 0.0, 5.0), 1.0, 1.0, 0.1), wind=None, randomize=False)


@scenario("lemniscate")
def lemniscate() -> Scenario:
    """A figure-eight (1.5 m half-width, ~1 m/s peak) in the default wind."""
    return _task("lemniscate", "figure-eight 3 m x 1.5 m at up to 1 m/s, default wind, 20 s",
                 ref.Lemniscate((0.0, 0.0, 5.0), 1.5, 0.6))


@scenario("square")
def square() -> Scenario:
    """A 2 m square at 0.5 m/s in the default wind."""
    return _task("square", "2 m square at 0.5 m/s, default wind, 20 s", ref.Square((0.0, 0.0, 5.0), 2.0, 0.5))


@scenario("strong-wind")
def strong_wind() -> Scenario:
    """The default helix in 8-12 m/s wind with severe turbulence and gusts (out of the default distribution)."""
    wind = WindSpec(mean=(8.0, 12.0), direction=None, turbulence="severe", altitude=5.0,
                    gusts=({"t_start": 8.0, "duration": 2.0, "amplitude": (3.0, 0.0, 0.0)},))
    return _task("strong-wind", "default helix in 8-12 m/s wind, severe Dryden, one 3 m/s gust at 8 s, 20 s",
                 ref.helix((0.0, 0.0, 5.0), 1.0, 1.0, 0.1), wind=wind)


__all__ = ["DEFAULT_WIND"]
