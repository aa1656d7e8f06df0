"""Control design: LQR design, the float golden model, the fixed-point header, golden vectors, the PI
comparison loop, and the Python binding of the fixed-point core (fxcore)."""
