"""Control: batched MPPI, costs, reference paths, history buffer, and scripted controllers."""
