"""Labels from people: the simulated crowd, the web survey and the crowdsourcing round trip."""
