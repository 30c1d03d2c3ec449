"""General sparse linear algebra under the morpher: supernodal Cholesky with nested-dissection
ordering, smoothed-aggregation AMG, greedy colouring, and the direct / Krylov factor the
predictor solves with.  Nothing here knows about meshes."""
