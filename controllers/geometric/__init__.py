"""Geometric and oracle controllers: the homography servo, point IBVS and PBVS."""
