"""The scenarios shipped with quadavoid: package data, read-only once installed."""
