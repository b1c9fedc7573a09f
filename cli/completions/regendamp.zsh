#compdef regendamp

_regendamp_completion() {
  eval $(env _TYPER_COMPLETE_ARGS="${words[1,$CURRENT]}" _REGENDAMP_COMPLETE=complete_zsh regendamp)
}

compdef _regendamp_completion regendamp