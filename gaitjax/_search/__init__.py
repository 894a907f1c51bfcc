"""Search on the biframe graph: the triple-cost kernel (``costs``), the exact streamed DP
(``dp``), its branch-and-bound form (``bounded_dp``), both a window of frames at a time
(``windowed``), batches of sequences (``batch``), the paper's A* (``astar``) and revised A*
(``revised_astar``)."""
