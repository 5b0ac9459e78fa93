"""The viser 3D view and tuning panel of the dashboard."""
from app.view.dashboard import DashboardView

__all__ = ["DashboardView"]
