"""A stand-in for Stable-Baselines3's ``Logger``: the real one's parameters (2.9's signature)."""


class Logger:
    def __init__(self, folder, output_formats):
        self.dir, self.output_formats = folder, output_formats
