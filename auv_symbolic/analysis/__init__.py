"""Exact analysis of the delayed loop: frequency responses, margins, the delay interval,
sea-state statistics (no Pade approximation anywhere).

The plant is a :class:`~auv_symbolic.LinearDelayModel`; the law a
:class:`~auv_symbolic.SuppressionLaw`, placed on the model by name as the
simulator does (:mod:`.loop`); the law's memory term enters in exact transfer
form (:mod:`.memory`).
"""

from .frequency import FrequencyResponse, frequency_response
from .interval import DelayInterval, delay_interval
from .margins import LoopMargins, loop_margins
from .roots import ClosedLoopRoots, abscissa_over_delay, closed_loop_roots, open_loop_roots
from .sea import ResponseStatistics, response_statistics

__all__ = ["ClosedLoopRoots", "DelayInterval", "FrequencyResponse", "LoopMargins", "ResponseStatistics",
           "abscissa_over_delay", "closed_loop_roots", "delay_interval", "frequency_response", "loop_margins",
           "open_loop_roots", "response_statistics"]
