"""Long operator work off the main thread, so the UI stays alive and Esc cancels.

An operator reads the scene on the main thread into :class:`Task` objects, a worker thread
runs each task's ``compute`` (numpy and scipy only — no bpy), and the main thread applies the
results only once every task has finished. Esc, or an error, therefore leaves the scene
exactly as it was: nothing is written before the end. From a window the operator runs modally
(progress bar, status-bar text naming the stage); in background mode (``blender -b``, the bpy
module) and from ``execute`` it runs the same job and waits for it.
"""

import threading
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import bpy
from bpy.props import FloatProperty


NAVIGATION = {"MOUSEMOVE", "INBETWEEN_MOUSEMOVE", "MIDDLEMOUSE", "WHEELUPMOUSE", "WHEELDOWNMOUSE", "TRACKPADPAN",
              "TRACKPADZOOM", "NDOF_MOTION"}


class Cancelled(Exception):
    """Raised inside a computation once the user asked to stop."""


@dataclass
class Task:
    """One object's work: ``compute(progress) -> result`` runs on the worker thread and calls
    ``progress(fraction, stage=None)``; ``apply(result) -> message`` runs on the main thread."""

    name: str
    compute: Callable
    apply: Callable


class Job:
    """Runs tasks one after the other on a worker thread; see the module docstring."""

    def __init__(self, tasks, refusals, cancel_at=None):
        self.tasks = tasks
        self.refusals = refusals
        self.cancel_at = cancel_at
        self.index = 0
        self.fraction = 0.0
        self.stage = ""
        self.outcomes = []  # (task, result, refusal or None), in task order
        self.failure = None  # an unexpected exception, re-raised on the main thread
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, name="OctaWave job", daemon=True)

    @property
    def cancelled(self):
        return self._cancel.is_set()

    def cancel(self):
        self._cancel.set()

    def start(self):
        self._thread.start()

    def done(self):
        return not self._thread.is_alive()

    def wait(self, tick=None):
        """Block until the worker ends, calling ``tick()`` every 50 ms; Ctrl-C cancels the
        worker (and still waits for it to stop)."""
        try:
            while self._thread.is_alive():
                self._thread.join(0.05)
                if tick is not None:
                    tick()
        except KeyboardInterrupt:
            self.cancel()
            self._thread.join()

    def progress(self, fraction, stage=None):
        """The worker's progress callback: overall fraction and stage text; raises Cancelled."""
        fraction = min(max(float(fraction), 0.0), 1.0)
        self.fraction = (self.index + fraction) / max(len(self.tasks), 1)
        if stage is not None:
            self.stage = stage
        if self.cancel_at is not None and self.fraction >= self.cancel_at:
            self.cancel()
        if self._cancel.is_set():
            raise Cancelled

    def _run(self):
        try:
            for self.index, task in enumerate(self.tasks):
                self.stage = task.name
                self.progress(0.0)
                try:
                    self.outcomes.append((task, task.compute(self.progress), None))
                except self.refusals as refusal:
                    self.outcomes.append((task, None, refusal))
            self.progress(1.0)
        except Cancelled:
            pass
        except BaseException as error:  # noqa: BLE001 - handed to the main thread as it is
            self.failure = error

    def finish(self, operator):
        """Apply every result (main thread) unless cancelled; report; the operator's return set."""
        if self.failure is not None:
            raise self.failure
        if self.cancelled:
            operator.report({"WARNING"}, "Cancelled: nothing was changed")
            return {"CANCELLED"}
        done = 0
        for task, result, refusal in self.outcomes:
            if refusal is None:
                try:
                    message = task.apply(result)
                except self.refusals as error:
                    refusal = error
            if refusal is not None:
                operator.report({"ERROR"}, f"{task.name}: {refusal}")
                continue
            operator.report({"INFO"}, f"{task.name}: {message}")
            done += 1
        return {"FINISHED"} if done else {"CANCELLED"}


class JobOperator:
    """Mixin for operators whose work is a :class:`Job`.

    Subclasses define ``refusals()`` (the exception types that mean "this input is refused";
    ValueError — every OctaWave refusal derives from it — and OSError by default) and ``tasks(context)``, which reads the scene and returns the tasks:
    it reports and skips refused objects itself, or raises one of ``refusals`` to refuse the
    whole run. ``after_finish(context)`` runs once results are applied.
    """

    cancel_at: FloatProperty(
        name="Cancel At", default=-1.0, min=-1.0, max=1.0, options={"HIDDEN", "SKIP_SAVE"},
        description="For scripts and tests: cancel as Esc would, once progress reaches this fraction (-1: never)")

    def refusals(self):
        return (ValueError, OSError)

    def settings(self):
        """The operator's properties as plain values, read on the main thread: the worker's
        computations use these, never the operator itself."""
        return SimpleNamespace(**{p.identifier: getattr(self, p.identifier)
                                  for p in self.properties.bl_rna.properties if p.identifier != "rna_type"})

    def tasks(self, context):
        raise NotImplementedError

    def after_finish(self, context):
        pass

    def _new_job(self, context):
        try:
            tasks = self.tasks(context)
        except self.refusals() as error:
            obj = context.active_object
            self.report({"ERROR"}, f"{obj.name}: {error}" if obj is not None else str(error))
            return None
        if not tasks:
            return None
        return Job(tasks, self.refusals(), None if self.cancel_at < 0 else self.cancel_at)

    def _finish(self, context, job):
        result = job.finish(self)
        if "FINISHED" in result:
            self.after_finish(context)
        return result

    def execute(self, context):
        job = self._new_job(context)
        if job is None:
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        try:
            job.start()
            job.wait(lambda: wm.progress_update(int(1000 * job.fraction)))
        finally:
            wm.progress_end()
        return self._finish(context, job)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        job = self._new_job(context)
        if job is None:
            return {"CANCELLED"}
        self._job = job
        self._started = time.monotonic()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1000)
        wm.modal_handler_add(self)
        job.start()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
        if event.type in NAVIGATION:
            return {"PASS_THROUGH"}  # looking around is fine while it works
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}  # editing is not: the scene must not change under the worker
        context.window_manager.progress_update(int(1000 * job.fraction))
        seconds = time.monotonic() - self._started
        text = "Cancelling…" if job.cancelled else f"{self.bl_label}: {job.stage} ({seconds:.0f} s) — Esc to cancel"
        context.workspace.status_text_set(text)
        if not job.done():
            return {"RUNNING_MODAL"}
        self._end_modal(context)
        return self._finish(context, job)

    def cancel(self, context):
        """Blender ends the operator (window closed): stop the worker, change nothing."""
        self._job.cancel()
        self._job.wait()
        self._end_modal(context)

    def _end_modal(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

