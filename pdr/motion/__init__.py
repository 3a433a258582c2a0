"""The phone's motion.

Causal tilt (:mod:`~pdr.motion.attitude`), carry and walking direction
(:mod:`~pdr.motion.carry`), steps, stride lengths and floor changes.
"""
