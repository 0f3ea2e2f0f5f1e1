"""The server's operations in domain terms (users, access, recordings, sessions, estimates,
calibration takes), shared by the API routes, the 3D view and the CLI; refusals are
server.errors exceptions."""
