"""Trial logs in and references out: CSV logs of real trials, and the next reference."""
