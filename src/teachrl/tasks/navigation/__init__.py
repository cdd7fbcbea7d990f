"""Exit any room: a mobile robot with a 2D laser (ir-sim), the paper's door predicates."""
