"""The local launcher: every service of config/pipeline.yaml as a supervised OS process."""
