"""Meshes and scene files shipped with softrice (Spot and the Utah teapot; see README.md)."""
