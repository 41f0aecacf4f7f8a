"""The MCAP recording (.mcap): schema, encoders, recorder, decoder, reader, diff."""
