"""Controllers for wheeled mobile manipulators: torques from time and state."""
