"""The leaderboards: records in, per-family boards out as Markdown, HTML and plots, with one finding per
section; and the replay of one episode as a GIF. Reads `results` (and the tiers of `protocol`) only."""
