"""Motion data: clip formats, kinematic trees, and the batched motion library."""
