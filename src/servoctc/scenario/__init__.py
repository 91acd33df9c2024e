"""Layer 7: a scenario (model + task + gains + options), batches of scenarios, scenario
and gains files.

Imports simulation and everything below.
"""

from .batch import batch_groups, simulate_batch
from .scenario import Scenario

__all__ = ["Scenario", "batch_groups", "simulate_batch"]
