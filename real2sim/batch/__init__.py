"""Batch builds: many captures to many scenes, on Ray (local or a cluster)."""
