"""
The benchmark's modes, one module each, run by ``benchmark`` (scope_ros.tools.benchmark).

:mod:`~scope_ros.tools.bench.tasks` the paper's comparison, :mod:`~scope_ros.tools.bench.scaling`
time and memory over N x T, :mod:`~scope_ros.tools.bench.active_cones` SCOPE where its cones
bind, :mod:`~scope_ros.tools.bench.latency` the installed planner over DDS. They share
:mod:`scope_ros.tools.report` (what they write) and :mod:`~scope_ros.tools.bench.timing`.
"""
