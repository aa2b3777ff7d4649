//! The spot viewer (filled in by the viewer issue).
