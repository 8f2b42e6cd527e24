// The VS Code client of `hitabc lsp`: starts the server over stdio for .hitab files.
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("hitab");
  const command = config.get("server.command", "hitabc");
  const args = config.get("server.args", ["lsp"]);
  const serverOptions = { command, args, transport: TransportKind.stdio };
  const clientOptions = {
    documentSelector: [{ scheme: "file", language: "hitab" }],
    initializationOptions: { debounce: config.get("server.debounce", 0.2) },
    synchronize: { fileEvents: vscode.workspace.createFileSystemWatcher("**/*.hitab") },
  };
  client = new LanguageClient("hitab", "HiTAB language server", serverOptions, clientOptions);
  client.start().catch((err) => {
    vscode.window.showErrorMessage(
      `Could not start '${command} ${args.join(" ")}' (${err.message}). ` +
        "Install hitabc (pip install 'hitabc[lsp]') or set hitab.server.command."
    );
  });
  context.subscriptions.push({ dispose: () => client && client.stop() });
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
