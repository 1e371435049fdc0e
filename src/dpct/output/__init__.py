"""What a plan looks like: the replay page and the figures."""
