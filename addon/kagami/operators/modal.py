# What the add-on's modal operators (Solve, Dress Person) share: a window timer that drives them,
# Blender's progress bar, and taking both down again.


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
