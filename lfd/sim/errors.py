"""Errors shared by all simulators."""

__all__ = ["SimulationDiverged"]


class SimulationDiverged(RuntimeError):
    """A simulation produced a non-finite or runaway state.

    The message names the state, the time and the parameters to change.
    Stages catch it, log it and exit non-zero without writing outputs, so a
    diverged run never shows up as a metric.
    """
