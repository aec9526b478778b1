/**
 * bp_server.h - the TCP connection server: one PC at a time (the served connection keeps the
 * controller until it closes or falls silent for pcTimeoutMs; another connection gets
 * `NAK 0 in_use` and is closed), events only to a signed-in connection, partial lines assembled,
 * lines over BP_MAX_LINE discarded up to their LF, close on mpRecv <= 0, and the job handshake
 * polled between socket events so events flow even with no PC connected.
 */
#ifndef BP_SERVER_H
#define BP_SERVER_H

#include "bp_session.h"

/** Task entry created by mpUsrRoot. Returns only after bpServerRequestStop (host builds). */
int bpServerTask(void);

/** Ask the server task to return (used by the host build; harmless on the controller). */
void bpServerRequestStop(void);
void bpServerClearStop(void);

/** The session of the running server (inspection by host tests only). */
BP_SESSION *bpServerSession(void);

#endif
