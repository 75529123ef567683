"""REST routers of the app, one module per resource."""
