"""What every relink process agrees on: geometry, messages, codec, keys and configuration."""
