"""Control laws (Gauss-Newton, Levenberg-Marquardt, adaptive) and the scale schedules that
change a feature's bandwidth or lambda during an episode."""
