"""Visual features: each builds s(I) from an image, its error to s* and its interaction
matrix L (ViSP's vpFeature split); each file also holds the factory of its servo."""
