"""The rerun blueprint of a layout: one tab per group of panels, each panel a view of the
entities its signals are logged to (pipeline/view/entities.py)."""
from __future__ import annotations

from .entities import (TIMELINE, entity, event_entity, text_entity, threshold_entity,
                       trial_root)
from .layout import Layout, Panel


def blueprint(layout: Layout):
    """The rrb.Blueprint that shows `layout`."""
    import rerun.blueprint as rrb     # here: rerun costs ~0.5 s to import, and only viewing needs it
    groups: dict = {}
    for panel in layout.panels:
        groups.setdefault(panel.group, []).append(_view(rrb, panel))
    tabs = [rrb.Vertical(*views, name=group) for group, views in groups.items()]
    root = rrb.Tabs(*tabs) if len(tabs) > 1 else (tabs[0] if tabs else rrb.Vertical())
    return rrb.Blueprint(root, rrb.TimePanel(timeline=TIMELINE), collapse_panels=True)


def panel_contents(panel: Panel) -> list[str]:
    """The entity paths a panel's view shows."""
    if panel.kind == "events":
        return [event_entity(s) for s in panel.signals]
    if panel.kind == "text":
        return [text_entity(s) for s in panel.signals]
    if panel.kind == "trials":
        return [trial_root(s) + "/**" for s in panel.signals]
    paths = [entity(s) for s in panel.signals] + [event_entity(s) for s in panel.markers]
    if panel.threshold is not None:
        paths.append(threshold_entity(panel.title))
    return paths


def _view(rrb, panel: Panel):
    contents = ["+ " + path for path in panel_contents(panel)]
    if panel.kind == "text":
        return rrb.TextLogView(origin="/", contents=contents, name=panel.title)
    ranges = None
    if panel.window is not None:
        ranges = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-panel.window),
                                      end=rrb.TimeRangeBoundary.cursor_relative())
    return rrb.TimeSeriesView(origin="/", contents=contents, name=panel.title, time_ranges=ranges)
