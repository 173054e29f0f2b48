"""Named scenarios: every simulation of the book (Ch. 3-10) and the QuavWind tasks.

``quav_gym.scenarios.get("ch6-s5")`` returns a fresh :class:`Scenario`; ``names()`` lists the ids
(docs/tasks.md#scenario-ids).
"""

from quav_gym.scenarios import ch3, ch4_ch5, ch6_ch7, ch8_ch10, tasks
from quav_gym.scenarios.base import InitialState, Scenario, WindSpec, get, names, register, scenario

__all__ = ["InitialState", "Scenario", "WindSpec", "ch3", "ch4_ch5", "ch6_ch7", "ch8_ch10", "get", "names",
           "register", "scenario", "tasks"]
