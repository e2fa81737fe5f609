# Die Seiten der Teilnehmenden: der Rahmen jeder Seite, die Einführung, der
# Rahmen der Einwilligung, die Verlosung, der Dank und der Widerruf.

## Jede Seite

site-name = Sophies Küche
footer-withdraw = Von der Studie zurücktreten
footer-privacy = Jede Person spielt einmal. Nichts, was Sie identifiziert (keine IP-Adresse, keine Browserdaten), wird gespeichert.
language-choice = Sprache

## Die Einführung (/)

study-description = Bringen Sie Sophie, einem kleinen Roboter, in einer virtuellen Küche bei, einen Kuchen zu backen. Sie lernt aus Ihren Rückmeldungen, durch Versuch und Irrtum.
intro-how-heading = So funktioniert es
intro-step-consent = Sie lesen die Einwilligungserklärung und stimmen ihr zu.
intro-step-teach = Sie lesen eine kurze Anleitung und unterrichten Sophie in der Küche, so lange Sie möchten.
intro-step-test = Wenn Sie meinen, dass sie so weit ist, versucht Sophie, den Kuchen allein zu backen.
intro-step-survey = { $items ->
    [one] Sie beantworten eine kurze Frage zu Ihrer Erfahrung.
   *[other] Sie beantworten { $items } kurze Fragen zu Ihrer Erfahrung.
}
intro-step-raffle = Wenn Sie möchten, nehmen Sie mit einer E-Mail-Adresse an der Verlosung teil.
intro-play-once = Bitte spielen Sie nur einmal.
intro-play-once-why = Am meisten lernen wir aus der ersten Begegnung mit Sophie.
intro-raffle = Alle, die die Studie abschließen, können an einer Verlosung teilnehmen ({ $tickets } Lose pro Teilnahme). Die E-Mail-Adresse wird getrennt von Ihren Antworten gespeichert und kann nicht mit ihnen verknüpft werden.
intro-progress = Bisher haben { $completed } von { $target } Teilnehmenden die Studie abgeschlossen.
intro-continue = Dort weitermachen, wo Sie aufgehört haben
intro-mturk-preview-heading = Nehmen Sie den HIT an, um zu beginnen.
intro-mturk-preview = Dies ist eine Vorschau: Sobald Sie den HIT auf Mechanical Turk angenommen haben, können Sie auf dieser Seite beginnen.
intro-begin = Beginnen
intro-unsupported = Leider kann dieser Browser das Spiel nicht ausführen (es braucht WebAssembly und ein Canvas). Bitte versuchen Sie eine aktuelle Version von Firefox, Chrome, Edge oder Safari.
intro-unsupported-back = Zurück zu { $platform }
intro-noscript = Das Spiel braucht JavaScript. Bitte erlauben Sie es für diese Seite.

## Die Einwilligung (/consent); ihre Abschnitte stehen in consent.ftl

consent-heading = Einwilligung zur Teilnahme
consent-lead = Bitte lesen Sie diese Seite. Sie erklärt die Studie in einfachen Worten.
consent-contact = Kontakt: { $contact }
study-contact = das Studienteam, unter der Adresse, die dort angegeben ist, wo Sie diese Studie gefunden haben
consent-agree = Ich stimme zu
consent-decline = Nein, danke

## Die Verlosung (/raffle)

raffle-heading = Die Verlosung
raffle-lead = Vielen Dank, dass Sie die Studie abgeschlossen haben. Wenn Sie möchten, nehmen Sie an der Verlosung teil: Jede Teilnahme hat { $tickets } Lose. Ihre E-Mail-Adresse wird für sich allein gespeichert, nur mit einer Zufallszahl und dem Datum, nie mit Ihrer Sitzung oder Ihren Antworten, und wird nur verwendet, um die Gewinnerinnen und Gewinner zu benachrichtigen.
raffle-email = E-Mail-Adresse:
raffle-enter = An der Verlosung teilnehmen
raffle-skip = Nein, danke, ich bin fertig

## Das Ende (/thanks) und die Rückkehr zu einer Plattform

thanks-heading = Vielen Dank!
thanks-finished = Ihre Sitzung ist abgeschlossen und vollständig sicher angekommen. Danke, dass Sie Sophie unterrichtet haben.
thanks-in-raffle = Sie nehmen an der Verlosung teil. Viel Glück!
thanks-once = Bitte nehmen Sie kein zweites Mal teil.
thanks-interest = Vielen Dank für Ihr Interesse an der Studie.
mturk-submitting = Ihr HIT wird an Mechanical Turk übermittelt. Wenn in einigen Sekunden nichts geschieht, drücken Sie die Schaltfläche.
mturk-submit = HIT übermitteln

## Der Widerruf (/withdraw)

withdraw-heading = Von der Studie zurücktreten
withdraw-what = Wenn Sie zurücktreten, wird alles gelöscht, was diese Studie über Ihre Sitzung gespeichert hat: das Spielprotokoll, Ihre Antworten und Ihre Zuteilung. Das kann nicht rückgängig gemacht werden.
withdraw-raffle = Eine Teilnahme an der Verlosung, falls Sie eine eingetragen haben, ist getrennt von Ihrer Sitzung gespeichert und lässt sich von ihr aus nicht finden; sie bleibt in der Verlosung, es sei denn, Sie bitten das Studienteam, Ihre Adresse zu entfernen.
withdraw-delete = Meine Daten löschen
withdraw-keep = Meine Daten behalten
withdraw-nothing = Dieser Browser hat keine Sitzung der Studie, daher gibt es hier nichts zu löschen.

## Seitentitel und die Ablehnungen der Formulare

title-welcome = Willkommen
title-consent = Einwilligung
title-play = Sophie unterrichten
title-questionnaire = Fragebogen
title-raffle = Verlosung
title-thanks = Vielen Dank
title-withdraw = Zurücktreten
consent-choose = Bitte wählen Sie „Ich stimme zu“ oder „Nein, danke“.
raffle-invalid-email = Bitte geben Sie eine E-Mail-Adresse wie name@example.org ein.
raffle-email-entered = Diese Adresse nimmt bereits an der Verlosung teil.
session-complete = Ihre Sitzung ist abgeschlossen.
declined-short = Danke, dass Sie die Studie in Betracht gezogen haben. Es wurde nichts über Sie gespeichert.
