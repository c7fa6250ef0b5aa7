"""The HTTP layer: routers, dependencies, middleware and the one error mapping."""
