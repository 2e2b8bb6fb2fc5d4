"""robolang: a BASIC-like robot language on a compute server and a simulated ABB IRB-6."""

__version__ = "0.1.0"
