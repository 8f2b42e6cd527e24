"""The example specs, demonstrations and scenarios that ship with hitabc, installed as the
package data of `hitabc.examples`; `hitabc examples DIR` copies them out."""
