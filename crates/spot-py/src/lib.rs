//! Python bindings for spot (filled in by the Python issue).
