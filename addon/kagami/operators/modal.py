# What the add-on's modal operators (Solve, Dress Person, Import Footage, Auto Pose, Camera from
# Person) share: a window timer that drives them, Blender's progress bar, the status line, and
# taking them down again.


def begin(operator, context, interval):
    """Start driving `operator.modal` by a timer every `interval` s, with the progress bar."""
    wm = context.window_manager
    operator._timer = wm.event_timer_add(interval, window=context.window)
    wm.progress_begin(0, 100)
    wm.modal_handler_add(operator)


def end(operator, context):
    """Remove the operator's timer (once) and the progress bar."""
    wm = context.window_manager
    if getattr(operator, "_timer", None) is not None:
        wm.event_timer_remove(operator._timer)
        operator._timer = None
    wm.progress_end()


def status(context, text, header=False):
    """Show "Kagami <text> — Esc to cancel" in the status bar (and, with `header`, the area's
    header); None clears them."""
    if context.workspace is not None:
        context.workspace.status_text_set(f"Kagami {text} — Esc to cancel" if text else None)
    if header and context.area is not None:
        context.area.header_text_set(f"Kagami {text}" if text else None)


# Called by the blocking paths of Solve and Dress Person (scripts, background mode) between two
# steps, where the modal path would return to Blender between two timer ticks: what an artist can
# do to the scene mid-solve (delete or rename the rig, change the frame range) a script or test
# does here, on the main thread, at the same point. Each is called as hook(bl_idname, fraction).
step_hooks = []


def run_step_hooks(idname, fraction):
    for hook in list(step_hooks):
        hook(idname, fraction)
