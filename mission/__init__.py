"""aerohumanoid.mission: YAML mission → checked steps → HierarchicalMachine dict → runner, log, report.

Typical use::

    from aerohumanoid.mission import load_mission, compile_mission, Runner
    compiled = compile_mission(load_mission("missions/hover.yaml", {"cruise": "1.5"}))
    result = Runner(compiled, backend, log_path="run.csv", report_path="run.json").run()
"""

from aerohumanoid.mission.backend import LOG_COLUMNS, Backend
from aerohumanoid.mission.compiler import CompiledMission, compile_mission
from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.language import Mission, Step, load_mission
from aerohumanoid.mission.metrics import MetricsRecorder
from aerohumanoid.mission.runner import Runner, RunResult, run_mission, unimplemented

__all__ = [
    "LOG_COLUMNS", "Backend", "CompiledMission", "compile_mission", "MissionError", "MissionInvalid",
    "Mission", "Step", "load_mission", "MetricsRecorder", "RunResult", "Runner", "run_mission", "unimplemented",
]
