"""The console's web pages (NiceGUI): the fleet overview at ``/`` and one loop's faceplate at
``/loop?ns=/tank1``. Each page reads the console node's models under its lock and draws what moved; every
command goes to the node (:class:`~ddpc_experiment.console.ros.ConsoleNode`), which asks the ROS node, and
the page shows the node's answer. ``read_only``: every command hidden.
"""

from __future__ import annotations

import asyncio
import time
import urllib.parse

from nicegui import background_tasks, ui

from ddpc_experiment.console.settings_form import format_value, parse_value
from ddpc_experiment.console.trends import by_series

WINDOWS = {"5 min": 300.0, "15 min": 900.0, "1 h": 3600.0, "whole run": None}  # of sample time
DEFAULT_WINDOW = "15 min"
REFRESH = 0.5  # s between a page's looks at the models
LEVEL_COLOURS = {"OK": "positive", "WARN": "warning", "ERROR": "negative", "STALE": "grey"}
DASHED = ("reference", "upper", "lower", "flow_min", "flow_max", "move limit")


def faceplate_url(loop: str) -> str:
    return "/loop?" + urllib.parse.urlencode({"ns": loop})


def _trace(series: str, times, values) -> dict:
    dashed = any(word in series for word in DASHED)
    return {"type": "scattergl" if len(times) > 5000 else "scatter", "mode": "lines", "name": series,
            "x": list(times), "y": list(values), "line": {"dash": "dash" if dashed else "solid",
                                                          "shape": "hv" if dashed else "linear"}}


def _layout(title: str, unit: str) -> dict:
    return {"title": {"text": title}, "margin": {"l": 70, "r": 20, "t": 40, "b": 40}, "height": 300,
            "xaxis": {"title": {"text": "t (s)"}}, "yaxis": {"title": {"text": unit}, "exponentformat": "e"},
            "legend": {"orientation": "h"}, "uirevision": "keep"}


class TrendPlot:
    """One panel of the trend ("outputs" or "inputs"), extended with the points that arrived since it drew."""

    def __init__(self, console, loop: str, panel: str, title: str, unit: str):
        self.console, self.loop, self.panel = console, loop, panel
        self.title, self.unit = title, unit
        self.window = WINDOWS[DEFAULT_WINDOW]
        self.series: list[str] = []
        self.serial = 0
        self.plot = ui.plotly({"data": [], "layout": _layout(title, unit)}).classes("w-full")
        self.plot.props(f'data-panel="{panel}"')

    def redraw(self) -> None:
        """Every point of the window, drawn anew (a new window, or a series seen for the first time)."""
        with self.console.lock:
            view = self.console.views.get(self.loop)
            if view is None:
                return
            points = [p for p in view.trend.window(self.window) if view.trend.panels.get(p.series) == self.panel]
            self.serial = view.trend.serial
            self.series = [s for s, panel in view.trend.panels.items() if panel == self.panel]
        lines = by_series(points)
        self.plot.update_figure({"data": [_trace(s, *lines.get(s, ([], []))) for s in self.series],
                                 "layout": self._window_layout(points)})

    def _window_layout(self, points) -> dict:
        layout = _layout(self.title, self.unit_text())
        if points:
            layout["xaxis"]["range"] = self._range(min(p.time for p in points), max(p.time for p in points))
        return layout

    def _range(self, first: float, last: float) -> list[float]:
        self.first = min(first, getattr(self, "first", first))
        return [self.first if self.window is None else max(self.first, last - self.window), last]

    def unit_text(self) -> str:
        """The unit of the panel: the controller's output_unit or input_unit (the plant's own)."""
        with self.console.lock:
            view = self.console.views.get(self.loop)
            unit = view.parameters.get(self.unit) if view is not None else None
        return str(unit) if unit else self.unit

    def refresh(self) -> None:
        with self.console.lock:
            view = self.console.views.get(self.loop)
            if view is None:
                return
            points = [p for p in view.trend.since(self.serial) if view.trend.panels.get(p.series) == self.panel]
            serial = view.trend.serial
        if not points:
            self.serial = serial
            return
        if any(p.series not in self.series for p in points):
            self.redraw()
            return
        lines = by_series(points)
        indices = [self.series.index(s) for s in lines]
        self.plot.run_plot_method("extendTraces", {"x": [lines[s][0] for s in lines],
                                                   "y": [lines[s][1] for s in lines]}, indices)
        self.plot.run_plot_method("relayout", {"xaxis.range": self._range(min(p.time for p in points),
                                                                          max(p.time for p in points))})
        self.serial = serial


async def _answer(future, timeout: float = 10.0):
    return await asyncio.wait_for(asyncio.wrap_future(future), timeout)


def build(console, read_only: bool) -> None:
    """Register the pages on NiceGUI's app for ``console`` (a ConsoleNode)."""

    @ui.page("/", title="ddpc console: fleet")
    def overview() -> None:
        ui.label("ddpc console: every loop on the domain").classes("text-h5")
        ui.label("State from /diagnostics (STALE: no status for three of its periods); late samples and Σe²/N "
                 "over what this console saw. Click a row for its faceplate.").classes("text-caption")
        search = ui.input("filter (any column)").props("clearable data-testid=filter").classes("w-96")
        columns = [{"field": "loop", "headerName": "loop", "sort": "asc"}, {"field": "state"},
                   {"field": "mode"}, {"field": "alarms", "flex": 3}, {"field": "late", "headerName": "late samples"},
                   {"field": "e2", "headerName": "Σe²/N (m²)"}, {"field": "sample"},
                   {"field": "age", "headerName": "last status"}]
        grid = ui.aggrid({"columnDefs": columns, "rowData": [], ":getRowId": "(params) => params.data.loop",
                          "defaultColDef": {"flex": 1, "sortable": True, "filter": True},
                          "rowSelection": {"mode": "singleRow", "checkboxes": False}}).classes("w-full h-[70vh]")
        grid.props("data-testid=fleet")
        count = ui.label().props("data-testid=count")

        shown: dict[str, dict] = {}  # loop -> its row as the grid has it

        def rows() -> None:
            """The rows that moved, as one transaction: with a thousand loops, the whole table sent anew every
            second kept the browser re-rendering it (a filter typed took more than 30 s to show its row)."""
            now = time.monotonic()
            with console.lock:
                table = console.fleet.rows(now)
            fresh = {row.loop: row.as_dict() for row in table}
            added = [row for loop, row in fresh.items() if loop not in shown]
            moved = [row for loop, row in fresh.items() if loop in shown and shown[loop] != row]
            if added or moved:
                grid.run_grid_method("applyTransaction", {"add": added, "update": moved})
                shown.update(fresh)
            count.set_text(f"{len(table)} loops")

        def search_changed(event) -> None:
            grid.run_grid_method("setGridOption", "quickFilterText", event.value or "")

        search.on_value_change(search_changed)
        grid.on("cellClicked", lambda event: ui.navigate.to(faceplate_url(event.args["data"]["loop"])))
        with console.lock:
            first = console.fleet.rows(time.monotonic())
        shown.update({row.loop: row.as_dict() for row in first})
        grid.options["rowData"] = list(shown.values())  # what the page opens with; then only what moved
        count.set_text(f"{len(first)} loops")
        ui.timer(1.0, rows)

    @ui.page("/loop", title="ddpc console: faceplate")
    def faceplate(ns: str = "/") -> None:
        loop = "/" + ns.strip("/") if ns.strip("/") else "/"
        console.submit(lambda: console.open(loop))
        with ui.row().classes("items-center w-full"):
            ui.link("← every loop", "/")
            ui.label(f"loop {loop}").classes("text-h5")
            state = ui.badge("…").props("data-testid=state")
            alarms = ui.label().classes("text-caption").props("data-testid=alarms")
        with ui.row().classes("items-center"):
            ui.label("mode:")
            mode_label = ui.label("…").classes("text-bold").props("data-testid=mode")
            modes = ui.row()
            window = ui.select(list(WINDOWS), value=DEFAULT_WINDOW, label="trend").classes("w-36")
        outputs = TrendPlot(console, loop, "outputs", "measured outputs, references, soft bounds", "output_unit")
        inputs = TrendPlot(console, loop, "inputs", "inputs, bounds, move limit", "input_unit")

        def window_changed(event) -> None:
            for plot in (outputs, inputs):
                plot.window = WINDOWS[event.value]
                plot.redraw()

        window.on_value_change(window_changed)
        with ui.row().classes("w-full items-start"):
            with ui.card():
                ui.label("setpoint (on the setpoint topic, in force at once)").classes("text-bold")
                setpoint_row = ui.row()
                setpoint_answer = ui.label().props("data-testid=setpoint-answer")
            with ui.card():
                ui.label("manual flows (manual_flows, used in manual)").classes("text-bold")
                manual_row = ui.row()
                manual_answer = ui.label().props("data-testid=manual-answer")
        with ui.row().classes("w-full items-start"):
            with ui.card():
                ui.label("controller").classes("text-bold")
                controller_health = ui.label().classes("whitespace-pre").props("data-testid=controller-health")
            with ui.card():
                ui.label("estimator").classes("text-bold")
                estimator_health = ui.label().classes("whitespace-pre").props("data-testid=estimator-health")
            with ui.card().classes("grow"):
                ui.label("node messages (warnings and the nodes' answers)").classes("text-bold")
                messages = ui.label().classes("whitespace-pre text-caption").props("data-testid=messages")
        ui.label("audit trail: who changed what, from what to what, at which sample").classes("text-h6")
        audit = ui.table(columns=[{"name": c, "label": c, "field": c, "align": "left"} for c in
                                  ("sample", "node", "who", "what")], rows=[], row_key="key").classes("w-full")
        audit.props("data-testid=audit dense")
        ui.label("settings (declared by the nodes: live ones may be set while the loop runs)").classes("text-h6")
        forms = ui.column().classes("w-full")
        drawn = {"forms": set(), "audit": -1, "sizes": (0, 0), "modes": None, "loading": False}

        async def command(node: str, name: str, text: str, answer) -> None:
            """Set ``name`` on ``node`` as ``ros2 param set`` does; show the node's answer."""
            kind, value = parse_value(text)
            try:
                ok, reason = await _answer(console.set_parameter(node, name, kind, value))
            except (TimeoutError, asyncio.TimeoutError) as error:
                ok, reason = False, f"no answer: {error}"
            text = f"{name} = {text}: " + ("accepted, in force from the node's next sample" if ok else
                                           f"refused by {node}: {reason}")
            answer.set_text(text)
            answer.classes(replace="text-positive" if ok else "text-negative")
            ui.notify(text, type="positive" if ok else "negative", multi_line=True)

        async def send_setpoint(entries) -> None:
            try:
                values = [float(entry.value) for entry in entries]
            except (TypeError, ValueError):
                setpoint_answer.set_text("type a number for each controlled output")
                return
            try:
                sent = await _answer(console.publish_setpoint(loop, values))
            except (TimeoutError, asyncio.TimeoutError) as error:
                setpoint_answer.set_text(f"not sent: {error}")
                return
            setpoint_answer.set_text(f"setpoint {values} sent; waiting for the controller's answer …")
            setpoint_answer.classes(replace="")
            drawn["setpoint"] = sent

        def draw_setpoint(size: int) -> None:
            setpoint_row.clear()
            with setpoint_row:
                entries = [ui.input(f"reference {i + 1}").props(f"data-testid=setpoint-{i + 1}").classes("w-28")
                           for i in range(size)]
                if not read_only:
                    ui.button("send", on_click=lambda: send_setpoint(entries)).props("data-testid=setpoint-send")

        def draw_manual(size: int, controller: str) -> None:
            manual_row.clear()
            with manual_row:
                entries = [ui.input(f"input {i + 1}").props(f"data-testid=manual-{i + 1}").classes("w-32")
                           for i in range(size)]
                if not read_only:
                    ui.button("set", on_click=lambda: command(
                        controller, "manual_flows", "[" + ", ".join(e.value or "" for e in entries) + "]",
                        manual_answer)).props("data-testid=manual-set")

        def draw_modes(controller: str, choices) -> None:
            modes.clear()
            with modes:
                for choice in choices:
                    button = ui.button(choice, on_click=lambda c=choice: command(controller, "control_mode", c,
                                                                                  manual_answer))
                    button.props(f"data-testid=mode-{choice}")
                    if read_only:
                        button.disable()

        def draw_form(node: str, form) -> None:
            with forms:
                with ui.expansion(f"{node}: {sum(f.live for f in form)} live settings", value=True).classes("w-full"):
                    with ui.grid(columns="auto 16rem auto auto 1fr").classes("items-center gap-x-4 gap-y-1"):
                        for field in (f for f in form if f.live):
                            ui.label(field.name).classes("font-mono")
                            entry = ui.input(value=field.text).props(f"dense data-testid=set-{node}-{field.name}")
                            answer = ui.label().classes("text-caption")
                            if read_only:
                                entry.disable()
                                ui.label("")
                            else:
                                ui.button("set", on_click=lambda n=field.name, e=entry, a=answer: command(
                                    node, n, e.value, a)).props(f"dense data-testid=send-{node}-{field.name}")
                            ui.label(f"{field.description} [{field.unit or '–'}]; valid: {field.valid}").classes(
                                "text-caption")
                            answer.props(f"data-testid=answer-{node}-{field.name}")
                    with ui.expansion("read-only while the node runs").classes("w-full"):
                        for field in (f for f in form if not f.live):
                            ui.label(f"{field.name} = {field.text} [{field.unit or '–'}]: {field.description}").classes(
                                "text-caption font-mono")

        async def load_forms() -> None:
            drawn["loading"] = True
            try:
                await _load_forms()
            finally:
                drawn["loading"] = False

        async def _load_forms() -> None:
            for node in sorted(set(console.roles.get(loop, {}).values())):
                if node in drawn["forms"]:
                    continue
                drawn["forms"].add(node)
                try:
                    form = await _answer(console.read_form(node))
                except (TimeoutError, asyncio.TimeoutError) as error:
                    drawn["forms"].discard(node)
                    with forms:
                        ui.label(f"{node}: no parameter services answered ({error}); trying again").classes(
                            "text-caption")
                    continue
                draw_form(node, form)

        def refresh() -> None:
            now = time.monotonic()
            outputs.refresh()
            inputs.refresh()
            with console.lock:
                view = console.views.get(loop)
                row = console.fleet.row(loop, now)
                roles = dict(console.roles.get(loop, {}))
                controller_form = console.forms.get(roles.get("controller", ""), [])
                audit_version = console.audit.version
                entries = console.audit.entries() if audit_version != drawn["audit"] else None
                loop_nodes = set(roles.values())
                log = list(view.log) if view is not None else []
                health = (view.controller_health(), view.estimator_health()) if view is not None else ({}, {})
                sizes = (view.reference_size, view.input_size) if view is not None else (0, 0)
                mode = view.parameters.get("control_mode", "") if view is not None else ""
            state.set_text(row.state)
            state.props(f"color={LEVEL_COLOURS.get(row.state, 'grey')}")
            alarms.set_text(row.alarms)
            # the mode in force is the controller's status; the parameter is what was asked, from the next sample
            mode_label.set_text((row.mode or "…") + (f" (asked: {mode})" if mode and mode != row.mode else ""))
            controller_health.set_text("\n".join(f"{k}: {v}" for k, v in health[0].items()) or "no sample yet")
            estimator_health.set_text("\n".join(f"{k}: {v}" for k, v in health[1].items()) or "no sample yet")
            messages.set_text("\n".join(f"{time.strftime('%H:%M:%S', time.localtime(stamp))} {node}: {text}"
                                        for stamp, level, node, text in log[-8:] if level >= 30 or
                                        "setpoint" in text))
            sent = drawn.get("setpoint")
            if sent is not None:
                reply = next(((level, text) for stamp, level, node, text in log
                              if stamp >= sent - 1.0 and "setpoint" in text and node == roles.get("controller")), None)
                if reply is not None:
                    refused = reply[0] >= 30
                    setpoint_answer.set_text(("refused by " if refused else "") + f"{roles['controller']}: {reply[1]}")
                    setpoint_answer.classes(replace="text-negative" if refused else "text-positive")
                    drawn["setpoint"] = None
            if sizes != drawn["sizes"] and sizes[0] and "controller" in roles:
                drawn["sizes"] = sizes
                draw_setpoint(sizes[0])
                draw_manual(sizes[1], roles["controller"])
            choices = next((f.choices for f in controller_form if f.name == "control_mode"), ())
            if choices and drawn["modes"] != choices:
                drawn["modes"] = choices
                draw_modes(roles["controller"], choices)
            if entries is not None:
                drawn["audit"] = audit_version
                audit.rows = [{"key": f"{c.node}{c.stamp_ns}", "sample": "pending" if c.sample is None else c.sample,
                               "node": c.node, "who": c.caller,
                               "what": ", ".join(f"{n}: {format_value(old) if old is not None else '?'} → "
                                                 f"{format_value(new)}" for n, (old, new) in c.values.items())}
                              for c in entries if c.node in loop_nodes]
                audit.update()
            if loop_nodes - drawn["forms"] and not drawn["loading"]:
                background_tasks.create(load_forms())

        ui.timer(REFRESH, refresh)
