"""Pick-and-place (the paper's section 4): predicates, simulators, expert and demonstrator."""

from teachrl.tasks.pickplace.task import PickPlaceTask

__all__ = ["PickPlaceTask"]
