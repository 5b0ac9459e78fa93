"""Survey maths: planning, camera geometry, triangulation and quality numbers.

Pure numpy, no I/O.  See planner.py, camera.py, triangulate.py and quality.py.
"""
from .camera import Camera, Photo, Pose, pixel_ray, project
from .planner import SurveyArea, SurveyPlan, TriggerPoint, ideal_photos, plan_survey
from .quality import RUN_FIELDS, assess_survey, photo_quality, survey_quality
from .triangulate import PixelNoise, check_points, dem_check, triangulate_rays

__all__ = ["Camera", "Photo", "Pose", "pixel_ray", "project", "SurveyArea", "SurveyPlan",
           "TriggerPoint", "ideal_photos", "plan_survey", "RUN_FIELDS", "assess_survey",
           "photo_quality", "survey_quality", "PixelNoise", "check_points", "dem_check",
           "triangulate_rays"]
