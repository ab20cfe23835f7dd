"""The synthetic studio: a performer (scripted or captured motion) seen by calibrated virtual cameras,
with ground truth.  Used by the capture service's ``synthetic`` source, the benches and the tests."""
