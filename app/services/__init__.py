"""Services between the HTTP routes, the viewer and ``core``: sessions, jobs, vocabularies."""
