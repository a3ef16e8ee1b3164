"""The plugin's first-load warm-up: a QgsTask compiling every kernel into the cache."""
import time


def test_an_empty_cache_is_seen_as_not_compiled(qgis_app, monkeypatch, tmp_path):
    from geotri_processing import bridge
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    assert bridge.kernel_cache_dir() == str(tmp_path / "empty")
    assert not bridge.kernels_cached()


def test_warmup_task_runs_in_the_task_manager_and_fills_the_cache(qgis_app,
                                                                   recording_feedback):
    """... and leaves the warnings of runs on other threads alone: its tiny
    inputs' warnings stay out of their logs, and the per-run hook works after it.
    (A guard: while numba compiles, its compiler holds every thread's warnings
    in a process-wide catch_warnings of its own, so the run's warnings issued
    meanwhile are not all delivered, with or without geotri's.)"""
    import warnings
    from qgis.core import QgsApplication
    from geotri_processing import bridge, plugin
    geotri = bridge.geotri_module()
    assert bridge.geotri_module() is not None
    ended, progress = [], []
    task = plugin.warmup_task()
    # The task manager deletes a task once it has ended: watch its signals.
    task.progressChanged.connect(progress.append)
    task.taskCompleted.connect(lambda: ended.append("completed"))
    task.taskTerminated.connect(lambda: ended.append("terminated"))
    assert "compiling kernels (first run only)" in task.description()
    QgsApplication.taskManager().addTask(task)
    guard = time.monotonic() + 3600          # a hang guard, not a speed check
    feedback, issued = recording_feedback(), 0
    with bridge.RunLog(feedback, geotri.GeotriWarning):    # a run on this thread, meanwhile
        while not ended:
            QgsApplication.processEvents()
            warnings.warn("a run's own warning", geotri.GeotriWarning)
            issued += 1
            time.sleep(0.05)
            assert time.monotonic() < guard, "the warm-up task never finished"
    assert ended == ["completed"]
    assert issued > 0 and set(feedback.warnings) <= {"a run's own warning"}
    assert warnings.showwarning is bridge._show_warning
    after = recording_feedback()
    with bridge.RunLog(after, geotri.GeotriWarning):
        warnings.warn("after the warm-up", geotri.GeotriWarning)
    assert after.warnings == ["after the warm-up"]
    assert progress and max(progress) == 100
    assert bridge.kernels_cached()
