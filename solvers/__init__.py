"""All-solutions direct geometrico-static problem (DGP) of under-constrained cable robots."""
