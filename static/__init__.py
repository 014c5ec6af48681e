"""The landing page's files, shipped with quadavoid as package data."""
