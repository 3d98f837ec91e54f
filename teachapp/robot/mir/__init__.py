"""A MiR base over rosbridge (the DFKI ``mir_robot`` driver's path, not an official MiR API):
:class:`~teachapp.robot.mir.base.MirBase`, its messages and its rate-paced twist sender."""
