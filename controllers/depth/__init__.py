"""The depth of the interaction matrix: the plane estimated online and the depth prior."""
