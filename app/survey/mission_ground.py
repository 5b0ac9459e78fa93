"""What a live survey flies over, built where it cannot hold up the flight loop: the plan and, for
the simulator, the terrain and check points (~1 s of numpy). ``POST /api/mission`` runs
``plan_and_ground`` in the costly-work process (app/api/costly.py) and hands the ground to the
simulator (``use_mission_ground``) before it starts the survey."""
from __future__ import annotations

from app.survey.config import SurveyConfig


def plan_and_ground(config: SurveyConfig, simulated: bool):
    """``(plan, (terrain, check points))``; ``simulated=False`` (a real vehicle flies over the real
    ground): ``(plan, None)``."""
    plan = config.plan()
    return plan, (mission_ground(config, plan) if simulated else None)


def mission_ground(config: SurveyConfig, plan) -> tuple:
    """(terrain, check points) of ``plan``, planned from ``config``."""
    from app.survey.config import survey_terrain  # looked up at the call (a test replaces it to catch a build)
    from app.survey.triangulate import check_points

    terrain = survey_terrain(config, plan)
    return terrain, check_points(terrain, plan.area, n=config.check_points, seed=config.seed)
