# Die Spielseite (/play): die Anleitung jeder Bedingung, für das Gerät der
# Teilnehmenden gesagt (ein Finger, wo der Hauptzeiger grob ist, sonst eine
# Maus) und immer auch für die Tastatur (docs/devices.md). Die Wörter des
# Spiels selbst stehen in game.ftl.

play-title = Bringen Sie Sophie bei, einen Kuchen zu backen
play-game-heading = Das Spiel
play-game-robot = Sophie ist ein kleiner Roboter in einer Küche mit einem Regal, einem Tisch und einem Ofen. Sie möchte einen Kuchen backen, weiß aber nicht, wie: Sie lernt, indem sie Dinge ausprobiert, und aus Ihren Rückmeldungen. Anfangs wird sie viele Fehler machen; das ist so gewollt.
play-game-cake = Für einen Kuchen müssen die Zutaten auf dem Blech verrührt und das Blech in den Ofen geschoben werden. Kommt etwas anderes in den Ofen oder ein unfertiges Blech, ist das eine Katastrophe: Die Küche wird zurückgesetzt, und Sophie fängt von vorn an.
play-game-start = Drücken Sie auf „Start“, um zu beginnen. Wenn Sie meinen, dass Sophie die Aufgabe gelernt hat, drücken Sie auf „Sophie ist bereit!“: Dann versucht sie es allein, ohne Ihre Hilfe; das dauert höchstens etwa 20 Sekunden. Ihre Punktzahl ist umso höher, je weniger Schritte sie braucht und je kürzer das Training war.
play-feedback-heading = Rückmeldung
play-feedback-mouse = Nach jeder von Sophies Aktionen können Sie ihr sagen, was Sie davon halten: Klicken Sie in die Küche und ziehen Sie nach oben für eine Belohnung (grün, gut) oder nach unten für eine Strafe (rot, schlecht). Je weiter Sie ziehen, desto stärker die Rückmeldung. Sophie lernt aus Ihrer Rückmeldung zu ihrer letzten Aktion.
play-feedback-touch = Nach jeder von Sophies Aktionen können Sie ihr sagen, was Sie davon halten: Legen Sie einen Finger auf die Küche und ziehen Sie nach oben für eine Belohnung (grün, gut) oder nach unten für eine Strafe (rot, schlecht). Je weiter Sie ziehen, desto stärker die Rückmeldung. Sophie lernt aus Ihrer Rückmeldung zu ihrer letzten Aktion.
play-feedback-keyboard = Mit der Tastatur: Wählen Sie die Küche mit der Tabulatortaste aus und drücken Sie dann den Pfeil nach oben (oder +) für eine Belohnung und den Pfeil nach unten (oder -) für eine Strafe; halten Sie die Umschalttaste für die stärkste.
play-guidance-heading = Lenken
play-guidance-mouse = Sie können Sophies Aufmerksamkeit auch lenken, bevor sie handelt: Klicken Sie mit der rechten Maustaste (oder mit gedrückter Alt-Taste) auf einen Gegenstand, um vorzuschlagen, dass ihre nächste Aktion ihn betrifft. Sophie bemerkt den Vorschlag nur, wenn der Gegenstand dort ist, wo sie steht, oder in ihren Händen.
play-guidance-touch = Sie können Sophies Aufmerksamkeit auch lenken, bevor sie handelt: Halten Sie einen Finger eine halbe Sekunde lang still auf einen Gegenstand, um vorzuschlagen, dass ihre nächste Aktion ihn betrifft. Sophie bemerkt den Vorschlag nur, wenn der Gegenstand dort ist, wo sie steht, oder in ihren Händen.
play-guidance-keyboard = Mit der Tastatur: In der Küche heben die Pfeile nach links und rechts einen Gegenstand nach dem anderen hervor, und die Eingabetaste lenkt Sophie auf den hervorgehobenen.
play-gaze = Bevor sie handelt, schaut Sophie nacheinander die Gegenstände an, die sie benutzen möchte. An ihrem Blick sehen Sie, was sie gerade erwägt.
play-object-heading = Rückmeldung zu einem Gegenstand
play-object = Sie können Ihre Rückmeldung auf einen Gegenstand richten: Beginnen Sie das Ziehen auf dem Gegenstand. Dann weiß Sophie, auf welchen Gegenstand sich Ihre Rückmeldung bezieht.
play-object-keyboard = Mit der Tastatur heben Sie den Gegenstand vorher mit den Pfeilen nach links und rechts hervor (Escape hebt keinen hervor).
play-back-to = Zurück zu { $platform }
