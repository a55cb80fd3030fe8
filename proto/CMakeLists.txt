# The DDS types, generated once by idlc into a static library every service links.
idlc_generate(TARGET as_proto FILES activesense.idl DEFAULT_EXTENSIBILITY final)
