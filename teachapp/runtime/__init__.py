"""Running the controller: the control loop (:mod:`~teachapp.runtime.loop`) and a wall-clock
runner thread (:mod:`~teachapp.runtime.realtime`)."""
