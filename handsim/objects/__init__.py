"""Object catalogue, mesh import/repair and geometric queries (see issue: objects)."""
